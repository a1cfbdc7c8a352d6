#!/usr/bin/env python3
"""OpenSim 4.6 JointReaction reference results on gait2392's tutorial trial (issue 34).

    python3 tools/crosscheck/opensim_gait_jr.py [--data DIR] [--out DIR]
        [--forces /work/oracle/opensim_gait_so/g2392_StaticOptimization_force.sto] [--name g2392_jr]
        [--also-tight]

gait2392/setup_JointReaction.xml as it stands (the "Estimating Joint Reaction Loads" tutorial):
AnalyzeTool on subject01_simbody_adjusted.osim + gait2392_SO_weak_Residual_Actuators.xml
(appended), foot_floor_loads.xml, subject01_walk1_Kinematics.sto unfiltered, 0.5-1.999 s, a
JointReaction analysis with step_interval 10, joint_names (ground_pelvis, hip_r, hip_r),
apply_on_bodies (child, child, parent), express_in_frame (ground, child, child); only the paths
are made absolute, and forces_file (the tutorial's ResultsStaticOptimization\\subject01_
StaticOptimization_force.sto, a Windows path) points at the SO force table of
opensim_gait_so.py's g2392 run (the same setup), as the tutorial does. --also-tight repeats it
with the forces of the 1e-10 SO (g2392_tight).

Each run is also timed as a whole fresh process (python3 -c "import opensim;
opensim.AnalyzeTool(setup).run()", summary "whole_process_per_tool_run"; --no-process-timing).

Outputs: <name>_setup.xml, <name>_JointReaction_ReactionLoads.sto (OpenSim's own, columns
<joint>_on_<body>_in_<frame>_{fx,fy,fz,mx,my,mz,px,py,pz}), <name>.log, summary.json (timings:
tool construction and run() separately, the whole process; per column peak |x| and RMS).
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402

osim = C.osim
np = C.np


def jr_setup(path, name, out, g23, forces):
    src = os.path.join(g23, "setup_JointReaction.xml")
    tool = osim.AnalyzeTool(src, False)
    tool.setName(name)
    tool.setModelFilename(os.path.join(g23, tool.getModelFilename().strip()))
    fs = tool.getForceSetFiles()
    new = osim.ArrayStr()
    for i in range(fs.getSize()):
        new.append(os.path.join(g23, fs.get(i).strip()))
    tool.setForceSetFiles(new)
    tool.setResultsDir(out)
    tool.setExternalLoadsFileName(os.path.join(g23, tool.getExternalLoadsFileName().strip()))
    tool.setCoordinatesFileName(os.path.join(g23, tool.getCoordinatesFileName().strip()))
    jr = osim.JointReaction.safeDownCast(tool.getAnalysisSet().get("JointReaction"))
    original_forces = jr.getForcesFileName()
    jr.setForcesFileName(forces)

    def arr(prop):
        p = jr.getPropertyByName(prop)
        return [osim.PropertyHelper.getValueString(p, i) for i in range(p.size())]

    settings = {"model": tool.getModelFilename(), "force_set_files": [new.get(i) for i in range(new.getSize())],
                "replace_force_set": tool.getReplaceForceSet(), "external_loads_file": tool.getExternalLoadsFileName(),
                "coordinates_file": tool.getCoordinatesFileName(),
                "lowpass_cutoff_frequency_for_coordinates": tool.getLowpassCutoffFrequency(),
                "initial_time": tool.getInitialTime(), "final_time": tool.getFinalTime(),
                "output_precision": tool.getOutputPrecision(),
                "solve_for_equilibrium_for_auxiliary_states": tool.getSolveForEquilibrium(),
                "analyses": [tool.getAnalysisSet().get(i).getConcreteClassName()
                             for i in range(tool.getAnalysisSet().getSize())],
                "jr_start_time": jr.getStartTime(), "jr_end_time": jr.getEndTime(),
                "jr_step_interval": jr.getStepInterval(), "jr_in_degrees": jr.getInDegrees(),
                "forces_file_in_tutorial_setup": original_forces, "forces_file": forces,
                "joint_names": arr("joint_names"), "apply_on_bodies": arr("apply_on_bodies"),
                "express_in_frame": arr("express_in_frame")}
    tool.printToXML(path)
    return settings


def run(out, name, setup):
    log = os.path.join(out, name + ".log")
    if os.path.exists(log):
        os.remove(log)
    osim.Logger.setLevelString("warn")
    osim.Logger.addFileSink(log)
    try:
        with C.quiet_stdout():
            a = time.perf_counter()
            tool = osim.AnalyzeTool(setup)
            b = time.perf_counter()
            ok = tool.run()
            c = time.perf_counter()
    finally:
        osim.Logger.removeFileSink()
        osim.Logger.setLevelString("error")
    if not ok:
        raise SystemExit(f"{name}: AnalyzeTool.run() returned false (see {log})")
    with open(log) as fh:
        warnings = [ln for ln in fh.read().splitlines() if ln.strip() and ".vtp" not in ln]
    return b - a, c - b, warnings


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=C.DATA)
    ap.add_argument("--out")
    ap.add_argument("--forces", default=os.path.join(C.ORACLE, "opensim_gait_so", "g2392_StaticOptimization_force.sto"))
    ap.add_argument("--name", default="g2392_jr")
    ap.add_argument("--also-tight", action="store_true",
                    help="also from the forces of the 1e-10 SO (g2392_tight_StaticOptimization_force.sto)")
    ap.add_argument("--no-process-timing", action="store_true",
                    help="skip timing a fresh process per run (opensim_gait_common.time_tool_process)")
    a = ap.parse_args()
    out = C.out_dir(a.out, __file__)
    g23 = os.path.join(a.data, "gait2392")
    if not os.path.isfile(a.forces):
        C.die(f"{a.forces}: no such force table; run opensim_gait_so.py first (or give --forces)")
    tim = C.Timings()
    C.timed_model_load(os.path.join(g23, "subject01_simbody_adjusted.osim"), tim, "g2392_model")
    jobs = [(a.name, os.path.abspath(a.forces))]
    if a.also_tight:
        tight = os.path.join(os.path.dirname(os.path.abspath(a.forces)), "g2392_tight_StaticOptimization_force.sto")
        if os.path.isfile(tight):
            jobs.append((a.name + "_tight", tight))
        else:
            print(f"--also-tight: {tight} not found, skipped")
    summary = {"machine": C.machine(), "runs": {}}
    for name, forces in jobs:
        setup = os.path.join(out, name + "_setup.xml")
        settings = jr_setup(setup, name, out, g23, forces)
        construct, seconds, warnings = run(out, name, setup)
        sto = os.path.join(out, f"{name}_JointReaction_ReactionLoads.sto")
        t, labels, arr, _ = C.read_sto(sto)
        per = {lab: {"peak_abs": float(np.abs(arr[:, k]).max()), "rms": float(np.sqrt(np.mean(arr[:, k] ** 2))),
                     "min": float(arr[:, k].min()), "max": float(arr[:, k].max())} for k, lab in enumerate(labels)}
        summary["runs"][name] = {"settings": settings, "setup": os.path.basename(setup), "output": os.path.basename(sto),
                                 "frames": len(t), "first_time": float(t[0]), "last_time": float(t[-1]),
                                 "columns": labels, "tool_construct_s": construct, "tool_run_s": seconds,
                                 "ms_per_frame": 1e3 * seconds / len(t), "warnings": warnings[:200],
                                 "per_column": per}
        tim.t[f"{name}_tool_run_s"] = seconds
        tim.t[f"{name}_tool_construct_s"] = construct
        print(f"{name}: {len(t)} frames {t[0]:.6f}..{t[-1]:.6f} s, {len(labels)} columns, AnalyzeTool.run() "
              f"{C.fmt_s(seconds)} ({1e3 * seconds / len(t):.1f} ms/frame), forces {forces}")
        for lab in labels:
            if lab.endswith(("_fx", "_fy", "_fz")):
                print(f"    {lab:<40} peak {per[lab]['peak_abs']:9.1f} N")
    if not a.no_process_timing:
        summary["whole_process_per_tool_run"] = {}
        for name, _ in jobs:
            sec, rc = C.time_tool_process("AnalyzeTool", os.path.join(out, name + "_setup.xml"))
            summary["whole_process_per_tool_run"][name] = {"seconds": sec, "exit_code": rc}
            tim.t[f"{name}_whole_process_s"] = sec
            print(f"{name}: a whole python process running AnalyzeTool(setup).run(): {C.fmt_s(sec)}")
    summary["timings"] = tim.finish()
    C.print_timings(summary["timings"])
    C.write_json(os.path.join(out, "summary.json"), summary)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
