#!/usr/bin/env python3
"""OpenSim 4.6 reads every file sinew writes (issue 13).

    python3 tools/crosscheck/opensim_reads.py MODEL.osim FILE.mot|FILE.sto ...

For every file: OpenSim's `TimeSeriesTable` (the OpenSim 4 API) and `Storage` (the GUI's
reader) load it, with the same rows, column labels and values as the file's text (read here
independently), and the `inDegrees` flag a motion needs. Every `.mot` is then played on the
model as the GUI does: `Storage` → `convertDegreesToRadians` → each frame's coordinate values
set on a state and realized to positions, with every coordinate of the model driven by a
column. Exit status 1 on the first failure, with the file and the reason.
"""
import argparse
import math
import sys


def fail(path, why):
    print(f"opensim_reads: {path}: {why}", file=sys.stderr)
    sys.exit(1)


def parse_text(path):
    """Header, labels and rows of an OpenSim table, by plain text parsing."""
    with open(path) as f:
        lines = f.read().splitlines()
    end = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader")
    header = dict(l.split("=", 1) for l in lines[:end] if "=" in l)
    labels = lines[end + 1].split("\t")
    rows = [[float(x) for x in l.split("\t")] for l in lines[end + 2:] if l.strip()]
    return header, labels, rows


def check_file(osim, model, path):
    header, labels, rows = parse_text(path)
    table = osim.TimeSeriesTable(path)
    got = list(table.getColumnLabels())
    if got != labels[1:]:
        fail(path, f"TimeSeriesTable labels {got} != file labels {labels[1:]}")
    if table.getNumRows() != len(rows):
        fail(path, f"TimeSeriesTable has {table.getNumRows()} rows, the file {len(rows)}")
    times = list(table.getIndependentColumn())
    worst = 0.0
    for k, row in enumerate(rows):
        worst = max(worst, abs(times[k] - row[0]))
        for c in range(len(labels) - 1):
            worst = max(worst, abs(table.getDependentColumnAtIndex(c)[k] - row[c + 1]) / max(1.0, abs(row[c + 1])))
    if worst > 1e-12:
        fail(path, f"TimeSeriesTable values differ from the file's by {worst:.3e}")
    sto = osim.Storage(path)
    if sto.getSize() != len(rows) or sto.getColumnLabels().getSize() != len(labels):
        fail(path, f"Storage reads {sto.getSize()} rows x {sto.getColumnLabels().getSize()} columns, "
                   f"the file has {len(rows)} x {len(labels)}")
    degrees = header.get("inDegrees", "no").strip().lower() == "yes"
    if sto.isInDegrees() != degrees:
        fail(path, f"Storage.isInDegrees() = {sto.isInDegrees()}, the header says inDegrees={header.get('inDegrees')}")
    if path.endswith(".mot"):
        if not degrees:
            fail(path, "a motion for the GUI must say inDegrees=yes")
        play(osim, model, path, sto, labels, rows)
    print(f"opensim_reads: {path}: OpenSim reads {len(rows)} rows x {len(labels) - 1} columns"
          + (", played on the model" if path.endswith(".mot") else ""))


def play(osim, model, path, sto, labels, rows):
    """Play the motion on the model as the GUI does and check the coordinates it sets."""
    state = model.initSystem()
    model.getSimbodyEngine().convertDegreesToRadians(sto)
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    free = [n for n in names if not coords.get(n).getLocked(state) and not coords.get(n).isDependent(state)]
    missing = [n for n in free if n not in labels]
    if missing:
        fail(path, f"no column for coordinate(s) {', '.join(missing)} of the model")
    col = {n: labels.index(n) for n in free}
    for k in range(sto.getSize()):
        vec = sto.getStateVector(k).getData()
        for n in free:
            c = coords.get(n)
            v = vec.get(col[n] - 1)
            expected = rows[k][col[n]]
            if c.getMotionType() == osim.Coordinate.Rotational:
                expected = math.radians(expected)
            if abs(v - expected) > 1e-9:
                fail(path, f"frame {k}: Storage gives {n} = {v}, the file {expected} (after degrees to radians)")
            c.setValue(state, v, False)
        model.assemble(state)
        model.realizePosition(state)
        for n in free:
            got = coords.get(n).getValue(state)
            if abs(got - vec.get(col[n] - 1)) > 1e-6:
                fail(path, f"frame {k}: the model holds {n} = {got} after assembly, the motion {vec.get(col[n] - 1)}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("files", nargs="+")
    a = ap.parse_args()
    try:
        import opensim as osim
    except ImportError:
        print("opensim_reads: skipped: `import opensim` failed (pip install opensim)")
        return
    model = osim.Model(a.model)
    for f in a.files:
        check_file(osim, model, f)


if __name__ == "__main__":
    main()
