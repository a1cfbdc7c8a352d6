#!/usr/bin/env python3
"""OpenSim 4.6's own filtering of coordinates, as its tools do it (issue 38).

    python3 tools/crosscheck/opensim_gait_filter.py [--data DIR] [--out DIR] [--lowpass-hz 6]
    python3 tools/crosscheck/opensim_gait_filter.py --motion M.mot --model MODEL.osim --window T0 T1 [--name N]

Default: arm26_InverseKinematics.mot with arm26.osim over the whole motion (0-1 s) and
gait10dof18musc/subject01_walk_IK.mot with subject01.osim over 0.5-1.9 s, both at 6 Hz.

The pipeline is OpenSim's, called through its own classes (InverseDynamicsTool::run and
AnalyzeTool do exactly this, see NOTES.md):

  Storage(file)                       the file as read (degrees if inDegrees=yes)
  storage.pad(storage.getSize()//2)   odd reflection about both ends, times reflected too
  storage.lowpassIIR(f)               resample at the smallest time step of the padded
                                      table (GCV quintic spline, interpolating) from its
                                      first time, then 3rd-order Butterworth forward+backward
  convertDegreesToRadians(storage)    rotational coordinates only (the model decides)
  GCVSplineSet(5, storage)            q, q', q'' at the resampled times (ID's q, u, udot)

The frames inside the window are the ones InverseDynamicsTool uses: from the last resampled
time <= T0 to the last one <= T1 (Storage::findIndex), so the first time is 0.4999993 s on the
walk, not 0.5.

Outputs (per motion, stem = the motion's file name without extension):
  <stem>_filtered_padded.sto  Storage after pad + lowpassIIR, all rows, file units (OpenSim's print)
  <stem>_filtered.sto         the same rows inside the window, file units (degrees / m)
  <stem>_resampled_padded.sto the padded table resampled at dtmin (Storage.resample(dtmin, 5)),
                              before the filter: the input of Signal::LowpassIIR
  <stem>_q.sto, _u.sto, _udot.sto   model units (rad, m; /s, /s^2) at the window frames, from
                              the quintic GCVSplineSet of the filtered radians (what ID uses)
  <stem>_udot_so.sto          the accelerations StaticOptimization targets: its states store
                              holds u sampled from the q spline at every resampled time, and
                              its target acceleration is the derivative of a second quintic
                              GCV spline through those u samples (not q'' of the q spline)
  summary.json                the settings, time grids, timings and the checks below

Checks of the reimplementation here (summary.json "checks_of_the_reimplementation"): Storage.pad
= odd reflection (pad_odd), the resampled grid = first padded time + k*dtmin, and
Signal::LowpassIIR = lowpass_iir (3rd-order Butterworth, bilinear with prewarping, y[0..2] =
x[0..2] on each pass, forward then backward), from the resampled table.

Checks (when a model is given): InverseDynamicsSolver at (q, u, udot) against OpenSim's own
InverseDynamicsTool (no external loads, muscles excluded) on the same motion: they should
agree to round-off, which shows these files are what the tool uses. With --so-check (default
on the walk) the static optimisation of the model with one unbounded CoordinateActuator
(optimal force 1) per coordinate and nothing else replaces the muscles, so OpenSim's SO
"activations" are exactly its generalized forces at its target accelerations: compared with
InverseDynamicsSolver at udot (ID's) and at udot_so.
"""

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402

osim = C.osim
np = C.np


def storage_times(s):
    a = osim.ArrayDouble()
    s.getTimeColumn(a)
    return np.array([a.get(i) for i in range(a.getSize())])


def storage_rows(s):
    """All rows of a Storage (from its state vectors: Storage.getDataColumn(label, Array) returns
    226 values for the 301 rows of the padded walk, so it is not used)."""
    rows = []
    for i in range(s.getSize()):
        d = s.getStateVector(i).getData()
        rows.append([d.get(k) for k in range(d.getSize())])
    return np.array(rows)


def lowpass_iir(x, T, fc):
    """Signal::LowpassIIR as reimplemented here (3rd-order Butterworth by the bilinear transform
    with prewarping, wa = tan(pi fc T); each pass starts with y[0..2] = x[0..2]; forward, then the
    same on the reversed output, reversed back). Checked against OpenSim in this script."""
    wa = math.tan(2 * math.pi * fc * T / 2)
    wa2, wa3 = wa * wa, wa * wa * wa
    b = np.array([wa3, 3 * wa3, 3 * wa3, wa3])
    a = np.array([1 + 2 * wa + 2 * wa2 + wa3, -3 - 2 * wa + 2 * wa2 + 3 * wa3, 3 - 2 * wa - 2 * wa2 + 3 * wa3,
                  -1 + 2 * wa - 2 * wa2 + wa3])
    b, a = b / a[0], a / a[0]

    def one(sig):
        y = np.zeros_like(sig)
        y[:3] = sig[:3]
        for i in range(3, len(sig)):
            y[i] = (b[0] * sig[i] + b[1] * sig[i - 1] + b[2] * sig[i - 2] + b[3] * sig[i - 3]
                    - a[1] * y[i - 1] - a[2] * y[i - 2] - a[3] * y[i - 3])
        return y

    return one(one(np.asarray(x, float))[::-1])[::-1]


def pad_odd(x, n):
    """Signal::Pad as reimplemented here: n points before and after, reflected about the end
    point and negated (2 x[0] - x[k], 2 x[-1] - x[-1-k])."""
    x = np.asarray(x, float)
    pre = 2 * x[0] - x[n:0:-1]
    post = 2 * x[-1] - x[-2:-2 - n:-1]
    return np.concatenate([pre, x, post])


def find_index(times, t):
    """Storage::findIndex: the last index with times[i] <= t (0 if none)."""
    i = int(np.searchsorted(times, t, side="right")) - 1
    return max(i, 0)


def write_table(path, name, labels, times, rows, in_degrees=False):
    with open(path, "w") as fh:
        fh.write(f"{name}\nversion=1\nnRows={len(times)}\nnColumns={len(labels) + 1}\n"
                 f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n")
        fh.write("time\t" + "\t".join(labels) + "\n")
        for t, r in zip(times, rows):
            fh.write(repr(float(t)) + "\t" + "\t".join(repr(float(x)) for x in r) + "\n")


def spline_eval(splines, labels, times, order):
    out = np.zeros((len(times), len(labels)))
    d = osim.StdVectorInt([0] * order)
    for j, lab in enumerate(labels):
        f = splines.get(lab)
        for i, t in enumerate(times):
            v = osim.Vector(1, float(t))
            out[i, j] = f.calcValue(v) if order == 0 else f.calcDerivative(d, v)
    return out


def filtered(motion, model_path, lowpass, window, tim, key):
    """OpenSim's pipeline on `motion`; returns a dict of arrays and labels."""
    t0 = time.perf_counter()
    s = osim.Storage(motion)
    in_deg = s.isInDegrees()
    raw_times = storage_times(s)
    n_raw = s.getSize()
    raw_rows = storage_rows(s)
    t_read = time.perf_counter() - t0
    a = time.perf_counter()
    s.pad(n_raw // 2)
    t_pad = time.perf_counter() - a
    padded_times = storage_times(s)
    padded_rows = storage_rows(s)
    dtmin = float(np.diff(padded_times).min())
    resampled = osim.Storage(s)
    resampled.resample(dtmin, 5)
    resampled_rows = storage_rows(resampled)
    a = time.perf_counter()
    s.lowpassIIR(lowpass)
    tim.t[f"{key}_storage_read_s"] = t_read
    tim.t[f"{key}_pad_s"] = t_pad
    tim.t[f"{key}_lowpassIIR_s"] = time.perf_counter() - a
    grid = storage_times(s)
    labels = [s.getColumnLabels().get(i) for i in range(1, s.getColumnLabels().getSize())]
    filt_file_units = storage_rows(s)
    lo, hi = window
    i0, i1 = find_index(grid, lo), find_index(grid, hi)
    mine_pad_t = pad_odd(raw_times, n_raw // 2)
    mine_pad = np.column_stack([pad_odd(raw_rows[:, j], n_raw // 2) for j in range(raw_rows.shape[1])])
    mine_filt = np.column_stack([lowpass_iir(resampled_rows[:, j], dtmin, lowpass)
                                 for j in range(resampled_rows.shape[1])])
    checks = {"pad_times_max_abs": float(np.abs(mine_pad_t - padded_times).max()),
              "pad_values_max_abs": float(np.abs(mine_pad - padded_rows).max()),
              "resample_grid_is_first_time_plus_k_dtmin_max_abs": float(np.abs(
                  storage_times(resampled) - (padded_times[0] + dtmin * np.arange(resampled.getSize()))).max()),
              "lowpass_iir_reimplemented_max_rel": float((np.abs(mine_filt - filt_file_units).max(axis=0)
                                                          / np.maximum(np.abs(filt_file_units).max(axis=0), 1e-12)).max())}
    res = {"labels": labels, "in_degrees": in_deg, "raw_times": raw_times, "padded_times": padded_times,
           "resampled_rows": resampled_rows, "resampled_times": storage_times(resampled), "checks": checks,
           "grid": grid, "i0": i0, "i1": i1, "filtered_file_units": filt_file_units, "storage": s}
    if model_path:
        t1 = time.perf_counter()
        model = osim.Model(model_path)
        model.initSystem()
        sr = osim.Storage(s)
        model.getSimbodyEngine().convertDegreesToRadians(sr)
        splines = osim.GCVSplineSet(5, sr)
        win = grid[i0:i1 + 1]
        res["q"] = spline_eval(splines, labels, win, 0)
        res["u"] = spline_eval(splines, labels, win, 1)
        res["udot"] = spline_eval(splines, labels, win, 2)
        # StaticOptimization's target: u sampled at every grid time, a quintic GCV spline through it.
        u_all = spline_eval(splines, labels, grid, 1)
        us = osim.Storage()
        lab_arr = osim.ArrayStr()
        lab_arr.append("time")
        for lab in labels:
            lab_arr.append(lab)
        us.setColumnLabels(lab_arr)
        for t, row in zip(grid, u_all):
            v = osim.Vector(len(labels), 0.0)
            for j, x in enumerate(row):
                v.set(j, float(x))
            us.append(float(t), v)
        usp = osim.GCVSplineSet(5, us)
        res["udot_so"] = spline_eval(usp, labels, win, 1)
        tim.t[f"{key}_splines_s"] = time.perf_counter() - t1
        res["model"] = model
    return res


def id_solver(model_path, labels, q, u, udot):
    """InverseDynamicsSolver (muscles off) at each row; columns in `labels` order."""
    model = osim.Model(model_path)
    fs = model.getForceSet()
    for i in range(fs.getSize()):
        fs.get(i).set_appliesForce(False)
    s = model.initSystem()
    cs = model.getCoordinateSet()
    uidx = []
    for lab in labels:
        s.updU().setToZero()
        cs.get(lab).setSpeedValue(s, 1.0)
        uidx.append(int(np.argmax([abs(s.getU().get(k)) for k in range(s.getNU())])))
    s.updU().setToZero()
    solver = osim.InverseDynamicsSolver(model)
    out = np.zeros_like(q)
    for i in range(q.shape[0]):
        for j, lab in enumerate(labels):
            cs.get(lab).setValue(s, float(q[i, j]), False)
            cs.get(lab).setSpeedValue(s, float(u[i, j]))
        model.realizeVelocity(s)
        ud = osim.Vector(s.getNU(), 0.0)
        for j in range(len(labels)):
            ud.set(uidx[j], float(udot[i, j]))
        tau = solver.solve(s, ud)
        for j in range(len(labels)):
            out[i, j] = tau.get(uidx[j])
    return out


def id_tool(out, model_path, motion, lowpass, window, name):
    t = osim.InverseDynamicsTool()
    t.setName(name)
    t.setModelFileName(model_path)
    t.setCoordinatesFileName(motion)
    t.setLowpassCutoffFrequency(lowpass)
    t.setStartTime(window[0])
    t.setEndTime(window[1])
    ex = osim.ArrayStr()
    ex.append("Muscles")
    t.setExcludedForces(ex)
    t.setResultsDir(out)
    t.setOutputGenForceFileName(name + ".sto")
    setup = os.path.join(out, name + "_setup.xml")
    t.printToXML(setup)
    tool = osim.InverseDynamicsTool(setup)
    with C.quiet_stdout():
        a = time.perf_counter()
        tool.run()
        sec = time.perf_counter() - a
    return os.path.join(out, name + ".sto"), sec


def so_check(out, model_path, motion, lowpass, window, labels, name):
    """OpenSim SO with one unbounded CoordinateActuator (optimal force 1) per coordinate as the
    only force: its activations are its generalized forces. Returns (times, labels, tau, s)."""
    m = osim.Model(model_path)
    m.updForceSet().clearAndDestroy()
    for lab in labels:
        ca = osim.CoordinateActuator(lab)
        ca.setName(lab + "_gf")
        ca.setOptimalForce(1.0)
        ca.setMinControl(-1e9)
        ca.setMaxControl(1e9)
        m.addForce(ca)
    m.finalizeConnections()
    mp = os.path.join(out, name + "_coordinate_actuators_only.osim")
    m.printToXML(mp)
    tool = osim.AnalyzeTool()
    tool.setName(name)
    tool.setModelFilename(mp)
    tool.setCoordinatesFileName(motion)
    tool.setLowpassCutoffFrequency(lowpass)
    tool.setInitialTime(window[0])
    tool.setFinalTime(window[1])
    tool.setResultsDir(out)
    so = osim.StaticOptimization()
    so.setStartTime(window[0])
    so.setEndTime(window[1])
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(1e-10)
    so.setMaxIterations(1000)
    tool.getAnalysisSet().cloneAndAppend(so)
    setup = os.path.join(out, name + "_setup.xml")
    tool.printToXML(setup)
    t2 = osim.AnalyzeTool(setup)
    with C.quiet_stdout():
        a = time.perf_counter()
        t2.run()
        sec = time.perf_counter() - a
    t, lab, act, _ = C.read_sto(os.path.join(out, name + "_StaticOptimization_activation.sto"))
    return t, [x[:-3] for x in lab], act, sec


def rel_err(a, b):
    """max |a-b| per column over max |b| of that column (norm-wise per coordinate)."""
    return {j: float(np.abs(a[:, j] - b[:, j]).max() / max(np.abs(b[:, j]).max(), 1e-12)) for j in range(a.shape[1])}


def process(out, tim, motion, model_path, lowpass, window, name, do_so):
    key = name
    r = filtered(motion, model_path, lowpass, window, tim, key)
    labels, grid, i0, i1 = r["labels"], r["grid"], r["i0"], r["i1"]
    s = r["storage"]
    s.setName(f"{name} filtered by OpenSim (pad + lowpassIIR {lowpass} Hz)")
    s.printResult(s, f"{name}_filtered_padded", out, -1, ".sto")
    padded_path = os.path.join(out, f"{name}_filtered_padded.sto")
    win = grid[i0:i1 + 1]
    write_table(os.path.join(out, f"{name}_filtered.sto"), f"{name} filtered, window", labels, win,
                r["filtered_file_units"][i0:i1 + 1], r["in_degrees"])
    info = {"motion": motion, "model": model_path, "lowpass_hz": lowpass, "window": list(window),
            "rows_in_file": int(len(r["raw_times"])), "pad_size": int(len(r["raw_times"]) // 2),
            "padded_rows": int(len(r["padded_times"])), "padded_first_time": float(r["padded_times"][0]),
            "padded_last_time": float(r["padded_times"][-1]), "resampled_rows": int(len(grid)),
            "resample_dt": float(grid[1] - grid[0]),
            "min_dt_of_padded_times": float(np.diff(r["padded_times"]).min()),
            "window_first_index": i0, "window_last_index": i1, "window_frames": int(i1 - i0 + 1),
            "window_first_time": float(win[0]), "window_last_time": float(win[-1]), "columns": labels,
            "in_degrees": bool(r["in_degrees"]),
            "checks_of_the_reimplementation": r["checks"],
            "outputs": [os.path.basename(padded_path), f"{name}_filtered.sto", f"{name}_resampled_padded.sto"]}
    write_table(os.path.join(out, f"{name}_resampled_padded.sto"), f"{name} padded and resampled, not filtered",
                labels, r["resampled_times"], r["resampled_rows"], r["in_degrees"])
    print(f"{name}: {info['rows_in_file']} rows, padded to {info['padded_rows']} "
          f"({info['padded_first_time']:.8f}..{info['padded_last_time']:.8f} s), resampled every "
          f"{info['resample_dt']:.12g} s to {info['resampled_rows']} rows; window {win[0]:.8f}..{win[-1]:.8f} s "
          f"({info['window_frames']} frames)")
    print("  reimplemented here: " + ", ".join(f"{k} {v:.1e}" for k, v in r["checks"].items()))
    if model_path:
        for part in ("q", "u", "udot", "udot_so"):
            write_table(os.path.join(out, f"{name}_{part}.sto"), f"{name} {part} (model units)", labels, win, r[part])
            info["outputs"].append(f"{name}_{part}.sto")
        mt = [r["model"].getCoordinateSet().get(l).getMotionType() for l in labels]
        rad = np.array([[np.radians(x) if (r["in_degrees"] and mt[j] == 1) else x for j, x in enumerate(row)]
                        for row in r["filtered_file_units"][i0:i1 + 1]])
        info["spline_interpolates_filtered_samples_max_abs"] = float(np.abs(rad - r["q"]).max())
        tau_q = id_solver(model_path, labels, r["q"], r["u"], r["udot"])
        sto, sec = id_tool(out, model_path, motion, lowpass, window, f"{name}_id_noloads")
        tim.t[f"{key}_id_tool_run_s"] = sec
        t_id, lab_id, tau_id, _ = C.read_sto(sto)
        cols = [lab_id.index(l + ("_force" if r["model"].getCoordinateSet().get(l).getMotionType() == 2
                                  else "_moment")) for l in labels]
        tau_id = tau_id[:, cols]
        e = rel_err(tau_q, tau_id)
        info["check_id_tool"] = {"times_equal": bool(len(t_id) == len(win) and np.abs(t_id - win).max() < 5e-9),
                                 "max_rel_err_per_coordinate": {labels[j]: v for j, v in e.items()},
                                 "worst": max(e.values())}
        print(f"  InverseDynamicsSolver at (q, u, udot) vs OpenSim's InverseDynamicsTool: worst "
              f"{max(e.values()):.2e} of a coordinate's peak |tau| (times equal: {info['check_id_tool']['times_equal']})")
        d = np.abs(r["udot_so"] - r["udot"]).max(axis=0)
        info["udot_so_minus_udot_max_abs"] = {labels[j]: float(d[j]) for j in range(len(labels))}
        if do_so:
            t_so, lab_so, tau_so, sec = so_check(out, model_path, motion, lowpass, window, labels, f"{name}_so_gf")
            tim.t[f"{key}_so_check_tool_run_s"] = sec
            cols = [lab_so.index(l) for l in labels]
            tau_so = tau_so[:, cols]
            common = [k for k in range(len(win)) if np.min(np.abs(t_so - win[k])) < 5e-9]
            rows_so = [int(np.argmin(np.abs(t_so - win[k]))) for k in common]
            tau_udot_so = id_solver(model_path, labels, r["q"], r["u"], r["udot_so"])
            e_so = rel_err(tau_udot_so[common], tau_so[rows_so])
            e_id = rel_err(tau_q[common], tau_so[rows_so])
            info["check_so_accelerations"] = {
                "so_frames": int(len(t_so)), "so_first_time": float(t_so[0]), "so_last_time": float(t_so[-1]),
                "frames_compared": len(common),
                "max_rel_err_with_udot_so": {labels[j]: v for j, v in e_so.items()},
                "max_rel_err_with_udot_of_q_spline": {labels[j]: v for j, v in e_id.items()},
                "worst_with_udot_so": max(e_so.values()), "worst_with_udot": max(e_id.values())}
            print(f"  OpenSim SO generalized forces ({len(t_so)} frames {t_so[0]:.8f}..{t_so[-1]:.8f} s) vs "
                  f"InverseDynamicsSolver: with udot_so worst {max(e_so.values()):.2e}, with udot (ID's) "
                  f"{max(e_id.values()):.2e} of peak")
    return info


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=C.DATA)
    ap.add_argument("--out")
    ap.add_argument("--lowpass-hz", type=float, default=6.0)
    ap.add_argument("--motion", help="one motion instead of the defaults")
    ap.add_argument("--model", help="its model (for radians, q/u/udot and the checks)")
    ap.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"))
    ap.add_argument("--name", help="output stem (default: the motion's file name)")
    ap.add_argument("--so-check", action="store_true", help="also the StaticOptimization check for --motion")
    a = ap.parse_args()
    out = C.out_dir(a.out, __file__)
    tim = C.Timings()
    if a.motion:
        t, _, _, _ = C.read_sto(a.motion)
        jobs = [(a.motion, a.model, tuple(a.window) if a.window else (float(t[0]), float(t[-1])),
                 a.name or os.path.splitext(os.path.basename(a.motion))[0], a.so_check)]
    else:
        jobs = [(os.path.join(a.data, "arm26_InverseKinematics.mot"), os.path.join(a.data, "arm26.osim"), (0.0, 1.0),
                 "arm26_InverseKinematics", True),
                (os.path.join(a.data, "gait10dof18musc", "subject01_walk_IK.mot"),
                 os.path.join(a.data, "gait10dof18musc", "subject01.osim"), (0.5, 1.9), "subject01_walk_IK", True)]
    summary = {"machine": C.machine(), "motions": {}}
    for motion, model, window, name, do_so in jobs:
        summary["motions"][name] = process(out, tim, motion, model, a.lowpass_hz, window, name, do_so)
    summary["timings"] = tim.finish()
    C.print_timings(summary["timings"])
    C.write_json(os.path.join(out, "summary.json"), summary)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
