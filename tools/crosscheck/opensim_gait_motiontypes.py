#!/usr/bin/env python3
"""OpenSim 4.6's view of every coordinate of the walking (and arm) models (issue 29, item 1).

    python3 tools/crosscheck/opensim_gait_motiontypes.py [--data DIR] [--out DIR] [MODEL.osim ...]

Default models: gait10dof18musc/subject01.osim, gait2392/subject01_simbody_adjusted.osim,
leg6dof9musc.osim, Rajagopal2016.osim, arm26.osim. For every coordinate (CoordinateSet order):
Coordinate::getMotionType (Rotational / Translational / Coupled), range, default value and
speed, default_locked, prescribed, clamped, is_free_to_satisfy_constraints, whether a
constraint makes it dependent (Coordinate::isDependent at the default state) and which
constraint, getUserSpecifiedMotionTypePriorTo40 (the legacy XML motion_type, if any), the joint,
its class, and for a CustomJoint the transform axes the coordinate drives (axis, function class,
a LinearFunction's slope and intercept). Also times osim.Model(file) and initSystem() per model
(best of --repeat loads, and the first).

Also the rule itself, on synthetic one-coordinate CustomJoints (rotation1 and/or translation1
driven through LinearFunction(slope, intercept), SimmSpline or Constant): synthetic_custom_joint_rules.

Output: motiontypes.json (model -> {load timings, counts, coordinates: [...]}, the synthetic
rules) and summary.json.
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402

osim = C.osim
np = C.np

MOTION = {0: "Undefined", 1: "Rotational", 2: "Translational", 3: "Coupled"}


def axes_of(joint, cname):
    cj = osim.CustomJoint.safeDownCast(joint)
    if cj is None:
        return None
    st = cj.getSpatialTransform()
    out = []
    for i in range(6):
        ax = st.getTransformAxis(i)
        names = ax.getCoordinateNamesInArray()
        names = [names.get(k) for k in range(names.getSize())]
        if cname not in names:
            continue
        f = ax.getFunction()
        d = {"axis_name": ax.getName(), "axis": [ax.getAxis().get(k) for k in range(3)],
             "coordinates": names, "function": f.getConcreteClassName()}
        lf = osim.LinearFunction.safeDownCast(f)
        if lf is not None:
            d["slope"], d["intercept"] = lf.getSlope(), lf.getIntercept()
        out.append(d)
    return out


def dependents(model, state):
    """dependent coordinate -> constraint (class, name, independent coordinates)."""
    res = {}
    cs = model.getConstraintSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        cc = osim.CoordinateCouplerConstraint.safeDownCast(c)
        if cc is not None:
            ind = cc.getIndependentCoordinateNames()
            res[cc.getDependentCoordinateName()] = {
                "constraint": c.getName(), "class": c.getConcreteClassName(), "enforced": cc.get_isEnforced(),
                "independent": [ind.get(k) for k in range(ind.getSize())],
                "function": cc.getFunction().getConcreteClassName()}
    return res


def describe(path, repeat):
    loads, inits = [], []
    for _ in range(max(repeat, 1)):
        a = time.perf_counter()
        m = osim.Model(path)
        b = time.perf_counter()
        s = m.initSystem()
        c = time.perf_counter()
        loads.append(b - a)
        inits.append(c - b)
    cs = m.getCoordinateSet()
    dep = dependents(m, s)
    coords = []
    for i in range(cs.getSize()):
        c = cs.get(i)
        j = c.getJoint()
        try:
            prior = c.getUserSpecifiedMotionTypePriorTo40()
            prior = MOTION.get(int(prior), str(prior))
        except Exception:  # noqa: BLE001
            prior = None
        coords.append({
            "name": c.getName(), "motion_type": MOTION[int(c.getMotionType())],
            "motion_type_code": int(c.getMotionType()), "range": [c.getRangeMin(), c.getRangeMax()],
            "default_value": c.getDefaultValue(), "default_speed_value": c.getDefaultSpeedValue(),
            "default_locked": bool(c.getDefaultLocked()), "prescribed": bool(c.get_prescribed()),
            "clamped": bool(c.getDefaultClamped()),
            "is_free_to_satisfy_constraints": bool(c.get_is_free_to_satisfy_constraints()),
            "is_dependent": bool(c.isDependent(s)), "is_constrained": bool(c.isConstrained(s)),
            "constraint": dep.get(c.getName()), "user_specified_motion_type_prior_to_40": prior,
            "joint": j.getName(), "joint_type": j.getConcreteClassName(),
            "joint_parent_frame": j.getParentFrame().findBaseFrame().getName(),
            "joint_child_frame": j.getChildFrame().findBaseFrame().getName(),
            "custom_joint_axes": axes_of(j, c.getName())})
    counts = {}
    for x in coords:
        counts[x["motion_type"]] = counts.get(x["motion_type"], 0) + 1
    return {"file": path, "model_name": m.getName(), "load_s_first": loads[0], "load_s_best": min(loads),
            "initSystem_s_first": inits[0], "initSystem_s_best": min(inits), "loads_timed": len(loads),
            "n_coordinates": cs.getSize(), "n_muscles": m.getMuscles().getSize(), "n_forces": m.getForceSet().getSize(),
            "n_bodies": m.getBodySet().getSize(), "n_joints": m.getJointSet().getSize(),
            "n_constraints": m.getConstraintSet().getSize(), "nq": s.getNQ(), "nu": s.getNU(),
            "motion_type_counts": counts, "coordinates": coords}


def _function(kind):
    if kind is None:
        return None
    if kind.startswith("Linear"):
        a, b = (float(x) for x in kind[7:-1].split(","))
        return osim.LinearFunction(a, b)
    if kind == "Constant":
        return osim.Constant(0.2)
    f = osim.SimmSpline()
    for x in (-1.0, 0.0, 1.0, 2.0):
        f.addPoint(x, 0.1 * x * x)
    return f


SYNTHETIC = [("Linear(1,0)", None), ("Linear(2,0)", None), ("Linear(1,0.3)", None), ("SimmSpline", None),
             ("Constant", None), (None, "Linear(1,0)"), (None, "Linear(2,0)"), (None, "SimmSpline"),
             ("SimmSpline", "Linear(1,0)"), ("Linear(1,0)", "SimmSpline"), ("Linear(2,0)", "Linear(1,0)"),
             ("Linear(1,0)", "Linear(1,0)")]


def synthetic_case(k):
    """getMotionType of a one-coordinate CustomJoint whose rotation1 and/or translation1 axis is
    driven by the coordinate through SYNTHETIC[k]'s functions (run in a child process: tearing
    these hand-built SWIG models down crashes the bindings)."""
    rot, trans = SYNTHETIC[k]
    m = osim.Model()
    b = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1, 1, 1))
    st = osim.SpatialTransform()
    names = osim.ArrayStr()
    names.append("c")
    keep = []
    for idx, kind in ((0, rot), (3, trans)):
        if kind is not None:
            ax = st.updTransformAxis(idx)
            ax.setCoordinateNames(names)
            f = _function(kind)
            keep.append(f)
            ax.setFunction(f)
    j = osim.CustomJoint("j", m.getGround(), osim.Vec3(0), osim.Vec3(0), b, osim.Vec3(0), osim.Vec3(0), st)
    m.addBody(b)
    m.addJoint(j)
    m.initSystem()
    print("RESULT " + MOTION[int(m.getCoordinateSet().get(0).getMotionType())], flush=True)
    os._exit(0)


def synthetic_rules():
    import subprocess
    out = []
    for k, (rot, trans) in enumerate(SYNTHETIC):
        r = subprocess.run([sys.executable, os.path.abspath(__file__), "--synthetic-case", str(k)],
                           capture_output=True, text=True)
        line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")), None)
        out.append({"rotation1_function": rot, "translation1_function": trans,
                    "motion_type": line[7:] if line else f"failed (exit {r.returncode})"})
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="*")
    ap.add_argument("--data", default=C.DATA)
    ap.add_argument("--out")
    ap.add_argument("--repeat", type=int, default=5, help="loads per model for the best time")
    ap.add_argument("--synthetic-case", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.synthetic_case is not None:
        synthetic_case(a.synthetic_case)
        return
    out = C.out_dir(a.out, __file__)
    tim = C.Timings()
    models = a.models or [os.path.join(a.data, p) for p in (
        "gait10dof18musc/subject01.osim", "gait2392/subject01_simbody_adjusted.osim", "leg6dof9musc.osim",
        "Rajagopal2016.osim", "arm26.osim")]
    res = {}
    for path in models:
        key = os.path.relpath(path, a.data) if path.startswith(a.data) else path
        with C.quiet_stdout():
            res[key] = describe(path, a.repeat)
        r = res[key]
        tim.t[f"{key}_load_s"] = r["load_s_first"]
        tim.t[f"{key}_initSystem_s"] = r["initSystem_s_first"]
        special = [f"{x['name']} ({x['motion_type']}{', locked' if x['default_locked'] else ''}"
                   f"{', dependent' if x['is_dependent'] else ''}, {x['joint_type']})"
                   for x in r["coordinates"] if x["motion_type"] != "Rotational" or x["default_locked"]
                   or x["is_dependent"] or x["joint_type"] not in ("CustomJoint", "PinJoint")]
        print(f"{key}: {r['n_coordinates']} coordinates {r['motion_type_counts']}, load {C.fmt_s(r['load_s_first'])} "
              f"(best {C.fmt_s(r['load_s_best'])}), initSystem {C.fmt_s(r['initSystem_s_first'])} "
              f"(best {C.fmt_s(r['initSystem_s_best'])})")
        print("    not plain rotational: " + "; ".join(special))
    rules = synthetic_rules()
    print("synthetic CustomJoint (rotation1 fn, translation1 fn) -> motion type: " +
          "; ".join(f"({r['rotation1_function']}, {r['translation1_function']}) {r['motion_type']}" for r in rules))
    C.write_json(os.path.join(out, "motiontypes.json"), {"machine": C.machine(), "models": res,
                                                         "synthetic_custom_joint_rules": rules})
    summary = {"machine": C.machine(), "timings": tim.finish(),
               "load_times": {k: {x: v[x] for x in ("load_s_first", "load_s_best", "initSystem_s_first",
                                                    "initSystem_s_best")} for k, v in res.items()}}
    C.write_json(os.path.join(out, "summary.json"), summary)
    C.print_timings(summary["timings"])
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
