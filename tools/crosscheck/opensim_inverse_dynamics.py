#!/usr/bin/env python3
"""Cross-check `sinew inverse-dynamics` against OpenSim 4.6's InverseDynamicsTool, both run here
on the same files (issues 33 and 38).

    python3 tools/crosscheck/opensim_inverse_dynamics.py [--sinew BIN] [--data DIR] [--tol 0.01]
        [--filter-tol 1e-6] [--only NAME ...]

Trials (data from tests/data/opensim/ unless --data says otherwise; forces_to_exclude = Muscles
as the tutorials' Setup_ID.xml):

  arm26_noloads   arm26.osim along arm26_InverseKinematics.mot, coordinates low-passed at 6 Hz
  g10_noloads     gait10dof18musc/subject01.osim along subject01_walk_IK.mot, 0.5-1.9 s, 6 Hz
  g10_grf         the same with the ground reactions subject01_walk_grf.xml
  g2392_noloads   gait2392/subject01_simbody_adjusted.osim along subject01_walk1_Kinematics.sto,
                  with the times and the filter of the tutorial's setup_static_optimization.xml
                  (0.5-1.999 s, no filter)
  g2392_grf       the same with its external_loads_file (foot_floor_loads.xml, whose right foot
                  takes the left foot's torque columns: both programs apply the file as written)

For each trial it checks that both programs evaluate the same frames (OpenSim's: with a filter,
the resampled grid from the last time at or before the start) and the same columns
(`<coordinate>_moment` / `_force` in OpenSim's multibody-tree order), and prints per column the
peak |tau| and the RMS difference as a fraction of it. The trials without loads check the
filtering (issue 38: pad, resample, third-order Butterworth, quintic spline) to round-off: the
bound is --filter-tol of each column's peak, above the 8 decimals OpenSim prints. The trials with
ground reactions check issue 33's bound, --tol (1 %) of each column's peak; the script also
splits the difference into the part without loads (q, q', q'' from the spline and the dynamics)
and the rest (the loads).

Timing, in this run: OpenSim's InverseDynamicsTool.run() per frame (it includes loading the model)
and as a whole fresh process (python3 -c "import opensim; ...run()"), beside sinew's frame loop per
frame (summary.json) and its whole process.

Exits 1 when a bound is exceeded, 2 when the frames or the columns differ.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402  (imports opensim quietly, without a log file)
import opensim_gait_id as ID  # noqa: E402  (its run_id: the InverseDynamicsTool set-up)

osim = C.osim
np = C.np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
DEFAULT_SINEW = os.path.join(REPO, "target", "release", "sinew")
DEFAULT_DATA = os.path.join(REPO, "tests", "data", "opensim")


def read_sto(path):
    """(times, labels, data) of a .sto written by sinew or OpenSim."""
    t, labels, data, _ = C.read_sto(path)
    return t, labels, data


def tutorial_settings(setup):
    """initial/final time, the coordinates' cut-off and the external loads of an AnalyzeTool setup."""
    root = ET.parse(setup).getroot()
    tool = root.find("AnalyzeTool")

    def text(tag):
        e = tool.find(tag)
        return e.text.strip() if e is not None and e.text else None

    return (float(text("initial_time")), float(text("final_time")),
            float(text("lowpass_cutoff_frequency_for_coordinates")), text("external_loads_file"),
            text("coordinates_file"))


def trials(data, only):
    g10 = os.path.join(data, "gait10dof18musc")
    g2392 = os.path.join(data, "gait2392")
    t0, t1, fc, loads, coords = tutorial_settings(os.path.join(g2392, "setup_static_optimization.xml"))
    out = [
        ("arm26_noloads", os.path.join(data, "arm26.osim"), os.path.join(data, "arm26_InverseKinematics.mot"),
         None, None, 6.0, None),
        ("g10_noloads", os.path.join(g10, "subject01.osim"), os.path.join(g10, "subject01_walk_IK.mot"), 0.5, 1.9, 6.0,
         None),
        ("g10_grf", os.path.join(g10, "subject01.osim"), os.path.join(g10, "subject01_walk_IK.mot"), 0.5, 1.9, 6.0,
         os.path.join(g10, "subject01_walk_grf.xml")),
        ("g2392_noloads", os.path.join(g2392, "subject01_simbody_adjusted.osim"), os.path.join(g2392, coords), t0, t1,
         fc, None),
        ("g2392_grf", os.path.join(g2392, "subject01_simbody_adjusted.osim"), os.path.join(g2392, coords), t0, t1, fc,
         os.path.join(g2392, loads)),
    ]
    return [t for t in out if not only or t[0] in only]


def opensim_id(work, name, model, motion, t0, t1, fc, loads):
    """OpenSim's InverseDynamicsTool through a setup file (opensim_gait_id.run_id); (sto path,
    run() seconds, whole fresh process seconds)."""
    st = read_sto(motion)[0]
    t0 = t0 if t0 is not None else float(st[0])
    t1 = t1 if t1 is not None else float(st[-1])
    lowpass = fc if fc is not None else -1.0
    sto, seconds = ID.run_id(work, name + "_opensim", model, motion, t0, t1, lowpass, loads)
    whole, code = C.time_tool_process("InverseDynamicsTool", os.path.join(work, name + "_opensim_setup.xml"))
    if code != 0:
        print(f"{name}: OpenSim's InverseDynamicsTool failed in a fresh process")
        sys.exit(2)
    return sto, seconds, whole


def sinew_id(exe, work, name, model, motion, t0, t1, fc, loads):
    """`sinew inverse-dynamics`; (sto path, summary, whole process s)."""
    out = os.path.join(work, name + "_sinew")
    cmd = [exe, "inverse-dynamics", model, "--motion", motion, "--out", out, "--no-plots", "--quiet"]
    if fc is not None and fc >= 0:
        cmd += ["--lowpass-hz", repr(fc)]
    if t0 is not None:
        cmd += ["--t-start", repr(t0), "--t-end", repr(t1)]
    if loads:
        cmd += ["--external-loads", loads]
    a = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=work)
    seconds = time.perf_counter() - a
    with open(os.path.join(out, "summary.json")) as fh:
        summary = json.load(fh)
    return os.path.join(out, "inverse_dynamics.sto"), summary, seconds


def compare(name, sinew_sto, opensim_sto):
    ts, ls, ds = read_sto(sinew_sto)
    to, lo, do = read_sto(opensim_sto)
    if ls != lo:
        print(f"{name}: columns differ:\n  sinew   {ls}\n  OpenSim {lo}")
        sys.exit(2)
    if len(ts) != len(to) or np.abs(ts - to).max() > 1e-9:
        print(f"{name}: frames differ: sinew {len(ts)} ({ts[0]:.8f}..{ts[-1]:.8f} s), "
              f"OpenSim {len(to)} ({to[0]:.8f}..{to[-1]:.8f} s)")
        sys.exit(2)
    peak = np.abs(do).max(axis=0)
    rms = np.sqrt(np.mean((ds - do) ** 2, axis=0))
    worst = np.abs(ds - do).max(axis=0)
    return lo, peak, rms, worst, len(ts), ts


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sinew", default=DEFAULT_SINEW)
    ap.add_argument("--data", default=DEFAULT_DATA)
    ap.add_argument("--tol", type=float, default=0.01, help="RMS difference / peak |tau| with loads (default 1 %%)")
    ap.add_argument("--filter-tol", type=float, default=1e-6,
                    help="RMS difference / peak |tau| without loads: the filter to round-off (default 1e-6)")
    ap.add_argument("--only", nargs="*", help="trial names")
    a = ap.parse_args()
    # OpenSim's tools run in a scratch directory: the paths given must not depend on the cwd.
    a.sinew, a.data = os.path.abspath(a.sinew), os.path.abspath(a.data)
    failed = []
    rms_of = {}
    with tempfile.TemporaryDirectory(prefix="sinew-id-") as work:
        for name, model, motion, t0, t1, fc, loads in trials(a.data, a.only):
            sto_o, run_s, whole_o = opensim_id(work, name, model, motion, t0, t1, fc, loads)
            sto_s, summary, whole_s = sinew_id(a.sinew, work, name, model, motion, t0, t1, fc, loads)
            labels, peak, rms, worst, frames, ts = compare(name, sto_s, sto_o)
            bound = a.tol if loads else a.filter_tol
            rel = rms / np.maximum(peak, 1e-12)
            rms_of[name] = dict(zip(labels, rms))
            what = ("ground reactions " + os.path.basename(loads)) if loads else "no loads (the filter to round-off)"
            filt = f"{fc:g} Hz" if fc is not None and fc >= 0 else "no filter"
            print(f"== {name}: {os.path.basename(model)} along {os.path.basename(motion)}, {filt}, {what}; "
                  f"{frames} frames {ts[0]:.7f}..{ts[-1]:.7f} s (the same in both)")
            print(f"   {'column':<26} {'peak |tau|':>11} {'RMS diff':>10} {'of peak':>9} {'max diff':>10}")
            for k, lab in enumerate(labels):
                flag = "  <-- over the bound" if rel[k] > bound else ""
                print(f"   {lab:<26} {peak[k]:>11.4f} {rms[k]:>10.2e} {rel[k]:>9.2e} {worst[k]:>10.2e}{flag}")
            print(f"   worst RMS difference {rel.max():.2e} of a column's peak (bound {bound:g})")
            base = summary.get("floating_base")
            if base:
                r = ", ".join(f"{c['column']} {c['peak_abs']:.2f} / {c['rms']:.2f}" for c in base["residuals"])
                print(f"   floating base ({base['body']}) residuals, peak / RMS: {r}")
            us = summary["mean_us_per_frame"]
            print(f"   time per frame: sinew {us:.1f} us (frame loop; whole process {whole_s:.3f} s), OpenSim "
                  f"InverseDynamicsTool.run() {1e6 * run_s / frames:.0f} us ({run_s:.3f} s with the model load; "
                  f"whole process {whole_o:.2f} s): {1e6 * run_s / frames / us:.0f}x per frame, "
                  f"{whole_o / whole_s:.0f}x whole process")
            if rel.max() > bound:
                failed.append(name)
        for loaded, bare in [("g10_grf", "g10_noloads"), ("g2392_grf", "g2392_noloads")]:
            if loaded in rms_of and bare in rms_of:
                with_l = np.array(list(rms_of[loaded].values()))
                without = np.array([rms_of[bare][k] for k in rms_of[loaded]])
                loads_part = np.sqrt(np.maximum(with_l ** 2 - without ** 2, 0.0))
                print(f"== {loaded}: of the RMS differences, without loads (q, q', q'' and the dynamics) up to "
                      f"{without.max():.2e}, the loads' share up to {loads_part.max():.2e} (N·m or N)")
    if failed:
        print(f"FAILED: {', '.join(failed)}")
        sys.exit(1)
    print("ok: sinew's inverse dynamics agrees with OpenSim 4.6's on every trial")


if __name__ == "__main__":
    main()
