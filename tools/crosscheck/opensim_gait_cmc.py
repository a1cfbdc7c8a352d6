#!/usr/bin/env python3
"""OpenSim 4.6 Computed Muscle Control reference run on gait10dof18musc's walk (issue 35).

    python3 tools/crosscheck/opensim_gait_cmc.py [--data DIR] [--out DIR] [--lowpass-hz 6] [--t0 0.6 --t1 1.9]

Takes about 100 s on this machine (one core). Settings (the gait10dof18musc pipeline's
OutputReference/CMC/walk_Setup_CMC.xml, except the filter and the precision, see below):
  model_file subject01.osim; force_set_files gait10dof_Reserve_Actuators.xml, appended
  (replace_force_set false); external_loads_file subject01_walk_grf.xml; desired_kinematics_file
  subject_adjusted_Kinematics_q.sto; initial_time 0.6, final_time 1.9;
  lowpass_cutoff_frequency 6 (the brief's and the GUI's default; the pipeline setup file has -1);
  solve_for_equilibrium_for_auxiliary_states true; cmc_time_window 0.005;
  use_fast_optimization_target true; optimizer_algorithm ipopt; numerical_derivative_step_size
  1e-5; optimization_convergence_tolerance 1e-5; optimizer_max_iterations 1000;
  maximum_number_of_integrator_steps 20000, maximum_integrator_step_size 1,
  minimum_integrator_step_size 1e-8, integrator_error_tolerance 1e-5; output_precision 16
  (the pipeline's 8 only rounds the files).
  task_set_file: the pipeline's gait10dof_Kinematics_Tracking_Tasks.xml is not in the data
  set, so this script writes cmc_tasks.xml: one CMC_Joint per coordinate of the model (all 10),
  on, weight 1, active (true false false), kp 100, kv 20, ka 1 (the gait2354 pipeline's
  CMC_Tasks.xml form and OpenSim's default tracking gains). No constraints file, no RRA controls.

Outputs (OpenSim's own, prefix <name>_ = walk_subject_): pErr.sto (desired minus actual, rad or
m, per coordinate), Actuation_force.sto (every actuator's force: muscles, FX FY MZ residuals,
reserves), controls.sto / controls.xml (excitations and actuator controls), states.sto,
Kinematics_q/u/dudt.sto, Actuation_power/speed.sto; plus cmc_setup.xml,
cmc_tasks.xml, cmc.log (OpenSim's warnings) and summary.json (timings, tracking error RMS and
peak per coordinate in deg / mm, residual and reserve RMS / peak, mean activations of the
tutorial's muscles).
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402

osim = C.osim
np = C.np


def tasks_file(path, model_path, kp=100.0, kv=20.0):
    m = osim.Model(model_path)
    cs = m.getCoordinateSet()
    names = []
    with open(path, "w") as fh:
        fh.write('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
                 '\t<CMC_TaskSet name="gait10dof18musc_tracking_tasks">\n\t\t<objects>\n')
        for i in range(cs.getSize()):
            n = cs.get(i).getName()
            names.append(n)
            fh.write(f'\t\t\t<CMC_Joint name="{n}">\n\t\t\t\t<on>true</on>\n\t\t\t\t<weight> 1</weight>\n'
                     '\t\t\t\t<wrt_body>-1</wrt_body>\n\t\t\t\t<express_body>-1</express_body>\n'
                     '\t\t\t\t<active>true false false </active>\n'
                     f'\t\t\t\t<kp> {kp:g}</kp>\n\t\t\t\t<kv> {kv:g}</kv>\n\t\t\t\t<ka> 1</ka>\n'
                     '\t\t\t\t<r0> 0 0 0</r0>\n\t\t\t\t<r1> 0 0 0</r1>\n\t\t\t\t<r2> 0 0 0</r2>\n'
                     f'\t\t\t\t<coordinate>{n}</coordinate>\n\t\t\t\t<limit>0</limit>\n\t\t\t</CMC_Joint>\n')
        fh.write("\t\t</objects>\n\t\t<groups />\n\t</CMC_TaskSet>\n</OpenSimDocument>\n")
    return names


def cmc_setup(path, name, out, g10, tasks, t0, t1, lowpass):
    t = osim.CMCTool()
    t.setName(name)
    t.setModelFilename(os.path.join(g10, "subject01.osim"))
    fs = osim.ArrayStr()
    fs.append(os.path.join(g10, "gait10dof_Reserve_Actuators.xml"))
    t.setForceSetFiles(fs)
    t.setReplaceForceSet(False)
    t.setResultsDir(out)
    t.setOutputPrecision(16)
    t.setInitialTime(t0)
    t.setFinalTime(t1)
    t.setSolveForEquilibrium(True)
    t.setMaximumNumberOfSteps(20000)
    t.setMaxDT(1.0)
    t.setMinDT(1e-8)
    t.setErrorTolerance(1e-5)
    t.setExternalLoadsFileName(os.path.join(g10, "subject01_walk_grf.xml"))
    t.setDesiredKinematicsFileName(os.path.join(g10, "subject_adjusted_Kinematics_q.sto"))
    t.setTaskSetFileName(tasks)
    t.setLowpassCutoffFrequency(lowpass)
    t.setTimeWindow(0.005)
    t.setUseFastTarget(True)
    osim.PropertyHelper.setValueString("ipopt", t.getPropertyByName("optimizer_algorithm"))
    osim.PropertyHelper.setValueDouble(1e-5, t.getPropertyByName("numerical_derivative_step_size"))
    osim.PropertyHelper.setValueDouble(1e-5, t.getPropertyByName("optimization_convergence_tolerance"))
    osim.PropertyHelper.setValueInt(1000, t.getPropertyByName("optimizer_max_iterations"))
    osim.PropertyHelper.setValueInt(0, t.getPropertyByName("optimizer_print_level"))
    osim.PropertyHelper.setValueBool(False, t.getPropertyByName("use_verbose_printing"))
    t.printToXML(path)


def rms(x):
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def rms_time(t, x):
    """RMS weighted by time (trapezoid), for tables sampled at the integrator's uneven steps."""
    t, x = np.asarray(t), np.asarray(x)
    if len(t) < 2 or t[-1] <= t[0]:
        return rms(x)
    y = x ** 2
    return float(np.sqrt(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)) / (t[-1] - t[0])))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=C.DATA)
    ap.add_argument("--out")
    ap.add_argument("--lowpass-hz", type=float, default=6.0)
    ap.add_argument("--t0", type=float, default=0.6)
    ap.add_argument("--t1", type=float, default=1.9)
    ap.add_argument("--name", default="walk_subject")
    ap.add_argument("--summarize-only", action="store_true",
                    help="do not run CMC; summarise the outputs already in --out (timings from its summary.json)")
    a = ap.parse_args()
    out = C.out_dir(a.out, __file__)
    g10 = os.path.join(a.data, "gait10dof18musc")
    tim = C.Timings()
    model = C.timed_model_load(os.path.join(g10, "subject01.osim"), tim, "g10_model")
    tasks = os.path.join(out, "cmc_tasks.xml")
    coords = tasks_file(tasks, os.path.join(g10, "subject01.osim"))
    setup = os.path.join(out, "cmc_setup.xml")
    cmc_setup(setup, a.name, out, g10, tasks, a.t0, a.t1, a.lowpass_hz)
    log = os.path.join(out, "cmc.log")
    if a.summarize_only:
        old = C.json.load(open(os.path.join(out, "summary.json")))["timings"]
        for k in ("cmc_tool_construct_s", "cmc_tool_run_s"):
            tim.t[k] = old[k]
        tim.t["whole_process_of_the_cmc_run_s"] = old.get("whole_process_of_the_cmc_run_s", old["whole_process_s"])
    else:
        if os.path.exists(log):
            os.remove(log)
        osim.Logger.setLevelString("warn")
        osim.Logger.addFileSink(log)
        try:
            with C.quiet_stdout():
                t_a = time.perf_counter()
                tool = osim.CMCTool(setup)
                t_b = time.perf_counter()
                ok = tool.run()
                t_c = time.perf_counter()
        finally:
            osim.Logger.removeFileSink()
            osim.Logger.setLevelString("error")
        tim.t["cmc_tool_construct_s"] = t_b - t_a
        tim.t["cmc_tool_run_s"] = t_c - t_b
        if not ok:
            C.die(f"CMCTool.run() returned false (see {log})")
    cs = model.getCoordinateSet()
    mtype = {cs.get(i).getName(): cs.get(i).getMotionType() for i in range(cs.getSize())}
    p = lambda s: os.path.join(out, f"{a.name}_{s}")  # noqa: E731
    t_all, labels, err_all, _ = C.read_sto(p("pErr.sto"))
    ta, la, fa, _ = C.read_sto(p("Actuation_force.sto"))
    # pErr's first row (t0) is all zeros: CMC spends [t0, t0 + 0.03] on the initial states and
    # its tracking starts there; the statistics use the rows from the first actuation time on.
    keep = t_all >= ta[0] - 1e-12
    t, err = t_all[keep], err_all[keep]
    track = {}
    for k, lab in enumerate(labels):
        c = lab
        for suf in ("_tracking",):
            c = c[:-len(suf)] if c.endswith(suf) else c
        rot = mtype.get(c, 1) == 1
        scale, unit = (180.0 / np.pi, "deg") if rot else (1e3, "mm")
        track[lab] = {"unit": unit, "rms": rms(err[:, k]) * scale, "peak_abs": float(np.abs(err[:, k]).max()) * scale,
                      "rms_native": rms(err[:, k]), "peak_native": float(np.abs(err[:, k]).max())}
    acts = {}
    for k, lab in enumerate(la):
        if lab in ("FX", "FY", "MZ") or lab.endswith("_reserve"):
            acts[lab] = {"rms": rms(fa[:, k]), "rms_time_weighted": rms_time(ta, fa[:, k]),
                         "peak_abs": float(np.abs(fa[:, k]).max())}
    tc, lc, uc, _ = C.read_sto(p("controls.sto"))
    muscles = {}
    for lab in ("soleus_r", "gastroc_r", "tib_ant_r", "vasti_r", "hamstrings_r", "soleus_l", "gastroc_l",
                "tib_ant_l", "vasti_l", "hamstrings_l"):
        if lab in lc:
            x = uc[:, lc.index(lab)]
            muscles[lab] = {"mean_excitation": float(x.mean()), "peak_excitation": float(x.max())}
    ts, ls, xs, _ = C.read_sto(p("states.sto"))
    for lab in list(muscles):
        key = next((s for s in ls if s.endswith(f"/{lab}/activation")), None)
        if key:
            x = xs[:, ls.index(key)]
            muscles[lab].update({"mean_activation": float(x.mean()), "peak_activation": float(x.max())})
    with open(log) as fh:
        warnings = [ln for ln in fh.read().splitlines() if ln.strip() and ".vtp" not in ln]
    outputs = sorted(f for f in os.listdir(out) if f.startswith(a.name + "_"))
    summary = {"machine": C.machine(), "setup": os.path.basename(setup), "tasks": os.path.basename(tasks),
               "tasks_settings": {"coordinates": coords, "kp": 100.0, "kv": 20.0, "ka": 1.0, "weight": 1.0},
               "settings": {"t0": a.t0, "t1": a.t1, "lowpass_cutoff_frequency": a.lowpass_hz, "cmc_time_window": 0.005,
                            "use_fast_optimization_target": True, "optimizer": "ipopt",
                            "optimization_convergence_tolerance": 1e-5, "numerical_derivative_step_size": 1e-5,
                            "integrator_error_tolerance": 1e-5, "solve_for_equilibrium_for_auxiliary_states": True,
                            "force_set_files": ["gait10dof_Reserve_Actuators.xml"], "replace_force_set": False},
               "pErr_rows": len(t_all), "pErr_first_time": float(t_all[0]), "pErr_last_time": float(t_all[-1]),
               "pErr_rows_used": int(keep.sum()), "tracking_stats_from_time": float(t[0]),
               "actuation_rows": len(ta), "actuation_first_time": float(ta[0]), "actuation_last_time": float(ta[-1]),
               "tracking_error": track, "residuals_and_reserves_N_or_Nm": acts, "muscles": muscles,
               "worst_rotational_tracking_rms_deg": max(v["rms"] for v in track.values() if v["unit"] == "deg"),
               "worst_rotational_tracking_peak_deg": max(v["peak_abs"] for v in track.values() if v["unit"] == "deg"),
               "warnings": warnings[:300], "warning_count": len(warnings), "outputs": outputs}
    summary["timings"] = tim.finish()
    if not a.summarize_only:
        summary["timings"]["whole_process_of_the_cmc_run_s"] = summary["timings"]["whole_process_s"]
    print(f"CMC {a.t0}-{a.t1} s: CMCTool.run() {C.fmt_s(tim.t['cmc_tool_run_s'])} "
          f"(construct {C.fmt_s(tim.t['cmc_tool_construct_s'])}), {len(t)} pErr rows, {len(warnings)} warning lines")
    for lab, v in track.items():
        print(f"    pErr {lab:<28} RMS {v['rms']:8.4f} {v['unit']}  peak {v['peak_abs']:8.4f} {v['unit']}")
    for lab, v in acts.items():
        print(f"    {lab:<28} RMS {v['rms']:8.2f} (time-weighted {v['rms_time_weighted']:8.2f})  peak {v['peak_abs']:8.2f}")
    C.print_timings(summary["timings"])
    C.write_json(os.path.join(out, "summary.json"), summary)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
