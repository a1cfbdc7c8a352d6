#!/usr/bin/env python3
"""OpenSim 4.6 InverseDynamicsTool reference results on the walking data (issue 33).

    python3 tools/crosscheck/opensim_gait_id.py [--data DIR] [--out DIR] [--no-variants]

DIR defaults to ../shared/data/opensim (from the repository) and /work/oracle/opensim_gait_id.
Runs, each through a setup file written into the output folder (the way the GUI and
`opensim-cmd run-tool` run it; every path in it absolute), with forces_to_exclude = Muscles
(as the gait10dof18musc pipeline's Setup_ID.xml):

  g10_grf        gait10dof18musc/subject01.osim, subject01_walk_IK.mot, 0.5-1.9 s, coordinates
                 low-passed at 6 Hz, external loads subject01_walk_grf.xml
  g10_noloads    the same without external loads
  g2392_grf      gait2392/subject01_simbody_adjusted.osim, subject01_walk1_Kinematics.sto, the
                 tutorial's time range 0.5-1.999 s and filter (-1: none, from its
                 setup_static_optimization.xml / setup_JointReaction.xml), foot_floor_loads.xml
Variants (quirk measurements, skipped with --no-variants):
  g10_grf_with_muscles   g10_grf without excluding the muscles (their passive force at the
                         default activation state enters the torques)
  g2392_grf_right_torque g2392_grf with the right foot's torque_identifier corrected to
                         right_foot_torque_ (the tutorial XML uses left_foot_torque_ for both
                         feet); shows what that quirk is worth
  load_interpolation     ExternalForce's values between samples (getForceAtTime etc.) against
                         GCVSplineSet(3), a natural cubic spline and linear interpolation
  datafile_resolution    where a relative <datafile> is looked for (see the function)
  g10_grf_legacy_fields  g10_grf with external_loads_model_kinematics_file and
                         lowpass_cutoff_frequency_for_load_kinematics (2 Hz) added to the XML:
                         OpenSim 4.6 ignores both (result identical)

Each reference run is also timed as a whole fresh process (python3 -c "import opensim;
opensim.InverseDynamicsTool(setup).run()", summary "whole_process_per_tool_run").
Each run writes <name>.sto (OpenSim's own output: columns <coordinate>_moment / _force, in
OpenSim's multibody order, not the coordinate set's), <name>_setup.xml, and the summary
summary.json: timings (tool.run() alone, model load, the whole process), frames, per
coordinate peak |tau| and RMS, the pelvis (floating base) residuals, and the differences of the
variants against their base run.
"""

import argparse
import os
import re
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402  (imports opensim, starts the process clock)

osim = C.osim
np = C.np


def id_setup(path, name, model, coords, t0, t1, lowpass, loads, results, exclude=("Muscles",)):
    t = osim.InverseDynamicsTool()
    t.setName(name)
    t.setModelFileName(model)
    t.setCoordinatesFileName(coords)
    t.setLowpassCutoffFrequency(lowpass)
    t.setStartTime(t0)
    t.setEndTime(t1)
    if loads:
        t.setExternalLoadsFileName(loads)
    ex = osim.ArrayStr()
    for e in exclude:
        ex.append(e)
    t.setExcludedForces(ex)
    t.setResultsDir(results)
    t.setOutputGenForceFileName(name + ".sto")
    t.printToXML(path)


def run_id(out, name, model, coords, t0, t1, lowpass, loads, exclude=("Muscles",)):
    setup = os.path.join(out, name + "_setup.xml")
    id_setup(setup, name, model, coords, t0, t1, lowpass, loads, out, exclude)
    tool = osim.InverseDynamicsTool(setup)
    with C.quiet_stdout():
        t_start = time.perf_counter()
        ok = tool.run()
        seconds = time.perf_counter() - t_start
    if not ok:
        raise SystemExit(f"{name}: InverseDynamicsTool.run() returned false")
    return os.path.join(out, name + ".sto"), seconds


def stats(path):
    t, labels, a, _ = C.read_sto(path)
    per = {}
    for k, lab in enumerate(labels):
        col = a[:, k]
        per[lab] = {"peak_abs": float(np.abs(col).max()), "rms": float(np.sqrt(np.mean(col ** 2))),
                    "min": float(col.min()), "max": float(col.max())}
    return t, labels, a, per


def diff(path_a, path_b):
    ta, la, a, _ = C.read_sto(path_a)
    tb, lb, b, _ = C.read_sto(path_b)
    if la != lb or len(ta) != len(tb):
        return {"error": "different columns or rows"}
    res = {}
    for k, lab in enumerate(la):
        peak = max(float(np.abs(a[:, k]).max()), 1e-12)
        d = b[:, k] - a[:, k]
        res[lab] = {"max_abs": float(np.abs(d).max()), "rms": float(np.sqrt(np.mean(d ** 2))),
                    "rms_pct_of_peak": 100.0 * float(np.sqrt(np.mean(d ** 2))) / peak}
    return res


def edited_xml(src, dst, datafile_abs, edit=None):
    """A copy of ExternalLoads XML `src` with an absolute datafile (and an optional text edit)."""
    with open(src) as fh:
        text = fh.read()
    text = re.sub(r"<datafile>[^<]*</datafile>", f"<datafile>{datafile_abs}</datafile>", text)
    if edit:
        text = edit(text)
    with open(dst, "w") as fh:
        fh.write(text)
    return dst


def natural_cubic(x, y):
    """Second derivatives of the natural cubic interpolating spline through (x, y) (Thomas algorithm)."""
    n = len(x)
    h = np.diff(x)
    a = np.zeros(n)
    b = np.ones(n)
    c = np.zeros(n)
    d = np.zeros(n)
    for i in range(1, n - 1):
        a[i], b[i], c[i] = h[i - 1] / 6, (h[i - 1] + h[i]) / 3, h[i] / 6
        d[i] = (y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]
    for i in range(1, n):
        w = a[i] / b[i - 1]
        b[i] -= w * c[i - 1]
        d[i] -= w * d[i - 1]
    m = np.zeros(n)
    m[-1] = d[-1] / b[-1]
    for i in range(n - 2, -1, -1):
        m[i] = (d[i] - c[i] * m[i + 1]) / b[i]
    return m


def natural_cubic_eval(x, y, m, t):
    i = min(max(int(np.searchsorted(x, t, side="right")) - 1, 0), len(x) - 2)
    h = x[i + 1] - x[i]
    A, B = (x[i + 1] - t) / h, (t - x[i]) / h
    return A * y[i] + B * y[i + 1] + ((A ** 3 - A) * m[i] + (B ** 3 - B) * m[i + 1]) * h * h / 6


def load_interpolation(model_path, xml, datafile, t0, t1, n=200, seed=33):
    """What ExternalForce does between samples: its getForceAtTime / getPointAtTime /
    getTorqueAtTime at random times against (a) OpenSim's GCVSplineSet(3) of the data file,
    (b) a natural cubic interpolating spline computed here, (c) linear interpolation. Columns
    by OpenSim's prefix rule (the identifier's columns in file order)."""
    model = osim.Model(model_path)
    el = osim.ExternalLoads(xml, True)
    model.addModelComponent(el)
    with C.quiet_stdout():
        model.initSystem()
    times_d, labels, data, _ = C.read_sto(datafile)
    sto = osim.Storage(datafile)
    gcv3 = osim.GCVSplineSet(3, sto)
    rng = np.random.default_rng(seed)
    ts = np.sort(rng.uniform(t0, t1, n))
    res = {"datafile_rows": int(len(times_d)), "datafile_time_range": [float(times_d[0]), float(times_d[-1])],
           "datafile_min_dt": float(np.diff(times_d).min()), "datafile_max_dt": float(np.diff(times_d).max()),
           "times_checked": n, "forces": {}}
    worst = {"gcv3": 0.0, "natural_cubic": 0.0, "linear": 0.0}
    for c in model.getComponentsList():
        if c.getConcreteClassName() != "ExternalForce":
            continue
        ef = osim.ExternalForce.safeDownCast(c)
        per = {}
        for kind, ident, getter in (("force", ef.get_force_identifier(), ef.getForceAtTime),
                                    ("point", ef.get_point_identifier(), ef.getPointAtTime),
                                    ("torque", ef.get_torque_identifier(), ef.getTorqueAtTime)):
            ident = ident.strip()
            if not ident or ident == "Unassigned":
                continue
            cols = [lab for lab in labels if lab.startswith(ident)]
            ys = [data[:, labels.index(col)] for col in cols]
            ms = [natural_cubic(times_d, y) for y in ys]
            d = {"gcv3": 0.0, "natural_cubic": 0.0, "linear": 0.0}
            scale = max(max(float(np.abs(y).max()) for y in ys), 1e-12)
            for t in ts:
                v = getter(float(t))
                for k, col in enumerate(cols):
                    ref = v.get(k)
                    d["gcv3"] = max(d["gcv3"], abs(gcv3.get(col).calcValue(osim.Vector(1, float(t))) - ref))
                    d["natural_cubic"] = max(d["natural_cubic"], abs(natural_cubic_eval(times_d, ys[k], ms[k], t) - ref))
                    d["linear"] = max(d["linear"], abs(float(np.interp(t, times_d, ys[k])) - ref))
            per[kind] = {"identifier": ident, "columns": cols, "max_abs_diff": d, "peak_abs_data": scale,
                         "max_rel_diff": {k: v / scale for k, v in d.items()}}
            for k in worst:
                worst[k] = max(worst[k], d[k] / scale)
        res["forces"][ef.getName()] = {"applied_to_body": ef.get_applied_to_body(),
                                       "force_expressed_in_body": ef.get_force_expressed_in_body(),
                                       "point_expressed_in_body": ef.get_point_expressed_in_body(), **per}
    res["worst_rel_diff"] = worst
    return res


def datafile_resolution(out, g10):
    """Where OpenSim 4.6 looks for an ExternalLoads XML's relative <datafile>: a setup file in
    root/, the loads XML in root/sub/ naming `grf.mot`; root/grf.mot holds the forces x2 and
    root/sub/grf.mot the original ones. Runs the tool from the setup file (the tool changes into
    the setup file's folder) and from Python without a setup file (process cwd = root/other/).
    Returns which copy each run used (and whether one copy alone is found)."""
    root = os.path.join(out, "variant_inputs", "datafile_resolution")
    for d in ("sub", "other"):
        os.makedirs(os.path.join(root, d), exist_ok=True)
    src_mot = os.path.join(g10, "subject01_walk_grf.mot")
    with open(src_mot) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    doubled = lines[:k + 2] + ["\t".join([v[0]] + [repr(2 * float(x)) for x in v[1:]])
                               for v in (line.split("\t") for line in lines[k + 2:] if line.strip())]
    model, ik = os.path.join(g10, "subject01.osim"), os.path.join(g10, "subject01_walk_IK.mot")
    with open(os.path.join(g10, "subject01_walk_grf.xml")) as fh:
        xml = re.sub(r"<datafile>[^<]*</datafile>", "<datafile>grf.mot</datafile>", fh.read())
    with open(os.path.join(root, "sub", "loads.xml"), "w") as fh:
        fh.write(xml)

    def place(in_root, in_sub):
        for where, what in ((root, in_root), (os.path.join(root, "sub"), in_sub)):
            p = os.path.join(where, "grf.mot")
            if os.path.exists(p):
                os.remove(p)
            if what == "x2":
                with open(p, "w") as fh:
                    fh.write("\n".join(doubled) + "\n")
            elif what == "x1":
                shutil.copyfile(src_mot, p)

    def pelvis_ty(sto):
        t, labels, arr, _ = C.read_sto(sto)
        return float(arr[0, labels.index("pelvis_ty_force")])

    res = {}
    cwd = os.getcwd()
    try:
        for case, in_root, in_sub in (("both", "x2", "x1"), ("only_next_to_xml", None, "x1"),
                                      ("only_next_to_setup", "x2", None)):
            place(in_root, in_sub)
            # 1. from a setup file in root/ (loads file given relative to it)
            setup = os.path.join(root, "setup.xml")
            id_setup(setup, "res_" + case, model, ik, 0.5, 0.55, 6.0, "sub/loads.xml", root)
            os.chdir(os.path.join(root, "other"))
            try:
                with C.quiet_stdout():
                    osim.InverseDynamicsTool(setup).run()
                v = pelvis_ty(os.path.join(root, "res_" + case + ".sto"))
            except Exception as e:  # noqa: BLE001
                v = f"failed: {str(e)[:120]}"
            # 2. from Python, no setup file, process cwd root/other/, loads XML given absolute
            t = osim.InverseDynamicsTool()
            t.setModelFileName(model)
            t.setCoordinatesFileName(ik)
            t.setLowpassCutoffFrequency(6.0)
            t.setStartTime(0.5)
            t.setEndTime(0.55)
            t.setExternalLoadsFileName(os.path.join(root, "sub", "loads.xml"))
            ex = osim.ArrayStr()
            ex.append("Muscles")
            t.setExcludedForces(ex)
            t.setResultsDir(root)
            t.setOutputGenForceFileName("py_" + case + ".sto")
            try:
                with C.quiet_stdout():
                    t.run()
                w = pelvis_ty(os.path.join(root, "py_" + case + ".sto"))
            except Exception as e:  # noqa: BLE001
                w = f"failed: {str(e)[:120]}"
            os.chdir(cwd)
            res[case] = {"from_setup_file_pelvis_ty_force_at_t0": v, "from_python_pelvis_ty_force_at_t0": w}
    finally:
        os.chdir(cwd)
    # The original forces give pelvis_ty_force ~ +0.66 N at the first frame, the doubled ones ~ -662 N.
    def which(v):
        return v if isinstance(v, str) else ("original (next to the XML)" if v > -100 else "x2 (next to the setup / cwd)")
    res["reading"] = {case: {k: which(v) for k, v in r.items()} for case, r in res.items()}
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=C.DATA, help="the opensim data folder (gait10dof18musc/, gait2392/)")
    ap.add_argument("--out", help="output folder (default /work/oracle/opensim_gait_id)")
    ap.add_argument("--no-variants", action="store_true", help="only the three reference runs")
    ap.add_argument("--no-process-timing", action="store_true",
                    help="skip timing a fresh process per reference run (opensim_gait_common.time_tool_process)")
    a = ap.parse_args()
    out = C.out_dir(a.out, __file__)
    tim = C.Timings()
    g10 = os.path.join(a.data, "gait10dof18musc")
    g23 = os.path.join(a.data, "gait2392")
    g10_model = os.path.join(g10, "subject01.osim")
    g10_ik = os.path.join(g10, "subject01_walk_IK.mot")
    g10_grf = os.path.join(g10, "subject01_walk_grf.xml")
    g23_model = os.path.join(g23, "subject01_simbody_adjusted.osim")
    g23_kin = os.path.join(g23, "subject01_walk1_Kinematics.sto")
    g23_grf = os.path.join(g23, "foot_floor_loads.xml")
    for p in (g10_model, g10_ik, g10_grf, g23_model, g23_kin, g23_grf):
        if not os.path.isfile(p):
            C.die(f"missing input {p}")
    C.timed_model_load(g10_model, tim, "g10_model")
    C.timed_model_load(g23_model, tim, "g2392_model")

    runs = [
        ("g10_grf", g10_model, g10_ik, 0.5, 1.9, 6.0, g10_grf, ("Muscles",)),
        ("g10_noloads", g10_model, g10_ik, 0.5, 1.9, 6.0, None, ("Muscles",)),
        ("g2392_grf", g23_model, g23_kin, 0.5, 1.999, -1.0, g23_grf, ("Muscles",)),
    ]
    variants = {}
    if not a.no_variants:
        work = os.path.join(out, "variant_inputs")
        os.makedirs(work, exist_ok=True)
        legacy = edited_xml(g10_grf, os.path.join(work, "g10_grf_legacy_fields.xml"),
                            os.path.join(g10, "subject01_walk_grf.mot"),
                            lambda s: s.replace("<datafile>", "<external_loads_model_kinematics_file>" + g10_ik +
                                                "</external_loads_model_kinematics_file>\n\t\t"
                                                "<lowpass_cutoff_frequency_for_load_kinematics>2"
                                                "</lowpass_cutoff_frequency_for_load_kinematics>\n\t\t<datafile>"))
        right = edited_xml(g23_grf, os.path.join(work, "g2392_grf_right_torque.xml"),
                           os.path.join(g23, "subject01_walk1_grf.mot"),
                           lambda s: s.replace("<torque_identifier>left_foot_torque_</torque_identifier>",
                                               "<torque_identifier>right_foot_torque_</torque_identifier>", 1))
        runs += [
            ("g10_grf_with_muscles", g10_model, g10_ik, 0.5, 1.9, 6.0, g10_grf, ()),
            ("g10_grf_legacy_fields", g10_model, g10_ik, 0.5, 1.9, 6.0, legacy, ("Muscles",)),
            ("g2392_grf_right_torque", g23_model, g23_kin, 0.5, 1.999, -1.0, right, ("Muscles",)),
        ]
        variants = {"g10_grf_with_muscles": "g10_grf", "g10_grf_legacy_fields": "g10_grf",
                    "g2392_grf_right_torque": "g2392_grf"}

    summary = {"machine": C.machine(), "runs": {}}
    for name, model, coords, t0, t1, lp, loads, excl in runs:
        sto, seconds = run_id(out, name, model, coords, t0, t1, lp, loads, excl)
        tim.t[f"{name}_tool_run_s"] = seconds
        t, labels, arr, per = stats(sto)
        pelvis = {k: v for k, v in per.items() if k.startswith("pelvis_")}
        summary["runs"][name] = {
            "settings": {"model": model, "coordinates_file": coords, "time_range": [t0, t1],
                         "lowpass_cutoff_frequency_for_coordinates": lp, "external_loads_file": loads,
                         "forces_to_exclude": list(excl)},
            "output": os.path.basename(sto), "frames": len(t), "first_time": float(t[0]),
            "last_time": float(t[-1]), "columns": labels, "tool_run_s": seconds,
            "us_per_frame": 1e6 * seconds / len(t), "per_coordinate": per, "pelvis_residuals": pelvis}
        print(f"{name}: {len(t)} frames {t[0]:.8f}..{t[-1]:.8f} s, InverseDynamicsTool.run() {C.fmt_s(seconds)} "
              f"({1e6 * seconds / len(t):.0f} us/frame)")
        if name in ("g10_grf", "g10_noloads", "g2392_grf"):
            for k, v in pelvis.items():
                print(f"    {k:<22} peak {v['peak_abs']:9.2f}  RMS {v['rms']:9.2f}")
    if not a.no_process_timing:
        summary["whole_process_per_tool_run"] = {}
        for name in ("g10_grf", "g10_noloads", "g2392_grf"):
            sec, rc = C.time_tool_process("InverseDynamicsTool", os.path.join(out, name + "_setup.xml"))
            summary["whole_process_per_tool_run"][name] = {"seconds": sec, "exit_code": rc}
            tim.t[f"{name}_whole_process_s"] = sec
            print(f"{name}: a whole python process running InverseDynamicsTool(setup).run(): {C.fmt_s(sec)}")
    for var, base in variants.items():
        d = diff(os.path.join(out, base + ".sto"), os.path.join(out, var + ".sto"))
        summary["runs"][var]["difference_from"] = base
        summary["runs"][var]["difference"] = d
        worst = max(d.items(), key=lambda kv: kv[1]["max_abs"])
        print(f"{var} vs {base}: largest difference {worst[1]['max_abs']:.4g} ({worst[0]}, "
              f"RMS {worst[1]['rms_pct_of_peak']:.3g} % of peak)")
    if not a.no_variants:
        summary["load_interpolation"] = {}
        for key, model, xml, datafile in (
                ("g10", g10_model, g10_grf, os.path.join(g10, "subject01_walk_grf.mot")),
                ("g2392", g23_model, g23_grf, os.path.join(g23, "subject01_walk1_grf.mot"))):
            r = tim.run(f"load_interpolation_{key}_s", load_interpolation, model, xml, datafile, 0.5, 1.9)
            summary["load_interpolation"][key] = r
            print(f"load interpolation {key}: ExternalForce vs GCVSplineSet(3) {r['worst_rel_diff']['gcv3']:.1e}, "
                  f"vs natural cubic spline {r['worst_rel_diff']['natural_cubic']:.1e}, vs linear "
                  f"{r['worst_rel_diff']['linear']:.1e} (relative to each column group's peak)")
        summary["datafile_resolution"] = tim.run("datafile_resolution_s", datafile_resolution, out, g10)
        for case, r in summary["datafile_resolution"]["reading"].items():
            print(f"datafile resolution, {case}: " + "; ".join(f"{k.split('_pelvis')[0]}: {v}" for k, v in r.items()))
    summary["timings"] = tim.finish()
    C.print_timings(summary["timings"])
    C.write_json(os.path.join(out, "summary.json"), summary)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
