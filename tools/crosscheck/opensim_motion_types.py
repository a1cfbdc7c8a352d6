#!/usr/bin/env python3
"""sinew's coordinate motion types against OpenSim's own (issue 29, item 1).

    python3 tools/crosscheck/opensim_motion_types.py [--sinew BIN] MODEL.osim ...

For every model: OpenSim 4.6's `Coordinate::getMotionType` of each independent, unlocked,
unprescribed coordinate (CoordinateSet order) and sinew's (`sinew inspect MODEL --q 0,... --json`, whose
`motion_types` is left out when every coordinate is rotational) must agree, name for name.
Prints one line per model; exit status 1 on the first disagreement, naming it.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

NAMES = {1: "rotational", 2: "translational", 3: "coupled"}


def opensim_types(osim, path):
    model = osim.Model(path)
    state = model.initSystem()
    out = []
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        # sinew takes locked and prescribed-by-constant coordinates as fixed (welded).
        if c.isDependent(state) or c.getDefaultLocked() or c.get_prescribed():
            continue
        out.append((c.getName(), NAMES.get(int(c.getMotionType()), "undefined")))
    return out


def sinew_types(sinew, path, n):
    args = [sinew, "inspect", path, "--q", ",".join(["0"] * n), "--json"]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"opensim_motion_types: {' '.join(args)} failed: {r.stderr.strip()}")
    v = json.loads(r.stdout)
    types = v.get("motion_types") or ["rotational"] * len(v["coordinates"])
    return list(zip(v["coordinates"], types))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="+")
    ap.add_argument("--sinew", default="target/release/sinew")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        models = [os.path.abspath(m) for m in a.models]
        sinew = os.path.abspath(a.sinew)
        os.chdir(tmp)  # OpenSim writes opensim.log into the working directory.
        import opensim as osim
        osim.Logger.setLevelString("error")
        osim.Logger.removeFileSink()
        for path in models:
            expect = opensim_types(osim, path)
            got = sinew_types(sinew, path, len(expect))
            if got != expect:
                diff = [f"{e[0]}: OpenSim {e[1]}, sinew {g[1]}" for e, g in zip(expect, got) if e != g]
                sys.exit(f"opensim_motion_types: {os.path.relpath(path, cwd)}: {'; '.join(diff) or (expect, got)}")
            counts = {}
            for _, t in expect:
                counts[t] = counts.get(t, 0) + 1
            print(f"{os.path.relpath(path, cwd)}: {len(expect)} coordinates, motion types as OpenSim's ({counts})")


if __name__ == "__main__":
    main()
