#!/usr/bin/env python3
"""OpenSim 4.6 metabolic probes on gait10dof18musc's muscles, at many muscle states (issue 36).

    python3 tools/crosscheck/opensim_gait_metabolics.py [--data DIR] [--out DIR] [--states 150] [--seed 36]
        [--so-activations /work/oracle/opensim_gait_so/g10_StaticOptimization_activation.sto]

Model: gait10dof18musc/subject01.osim (18 Millard2012EquilibriumMuscle, compliant tendons, fibre
damping 0.1, minimum activation 0.01). Probes added to it, all with report_total_metabolics_only
false (outputs <probe>_TOTAL, <probe>_BASAL and <probe>_<muscle> per muscle, in W):

  Umberger2010MuscleMetabolicsProbe, every combination of use_Bhargava_recruitment_model,
  include_negative_mechanical_work, forbid_negative_total_power,
  enforce_minimum_heat_rate_per_muscle (16), each
    - "all":  activation_maintenance, shortening and mechanical work on; basal off and on
    - "AM", "S", "W": that component alone (basal off)
  Bhargava2004MuscleMetabolicsProbe, every combination of use_force_dependent_shortening_prop_
  constant, include_negative_mechanical_work, forbid_negative_total_power,
  enforce_minimum_heat_rate_per_muscle (16), each
    - "all": activation, maintenance, shortening, mechanical work on; basal off and on
    - "A", "M", "S", "W": that component alone (basal off)
  "custom" probes (one per component set, default option flags): per-muscle slow-twitch ratios
  drawn in [0.1, 0.9], a provided muscle mass on every third muscle, aerobic_factor 1.3 (Umberger),
  basal_coefficient 1.1, basal_exponent 0.9, muscle_effort_scaling_factor 0.8, Bhargava constants
  changed; the parameters are in the JSON.

States (each: coordinates and speeds set, every muscle's activation and fibre-length state set,
realizeVelocity, the excitations written with Model.setControls, realizeDynamics, then every
probe's getProbeOutputs):
  random   --states states: q = a frame of the filtered walk (opensim's own IK frames) plus
           U(-0.15, 0.15) rad / m, u ~ U(-4, 4) rad/s (m/s for translations /4), activation state
           ~ U(0, 1) (some below the 0.01 floor), excitation ~ U(0, 1) with 10 % exactly 0 and
           10 % equal to the activation; fibre lengths from Model.equilibrateMuscles at that
           state, then 70 % of them scaled by U(0.97, 1.03) (a fibre-length state off the
           equilibrium makes OpenSim's Millard model compute a fibre velocity of either sign;
           fibre velocity is whatever OpenSim computes, it cannot be set)
  walk_so  the 85 frames of opensim_gait_so.py's g10 static optimisation (if its activation
           table exists): q, u from the walk filtered at 6 Hz (GCV splines, as the tools), the SO
           activations, excitation = activation (what SO-based metabolics assume), fibre lengths
           from Model.equilibrateMuscles

Output metabolics.json:
  probes: name -> {class, options (every property), muscle parameters (ratio_slow_twitch_fibers,
          muscle mass used (getMuscleMass), specific tension, density, provided mass, Bhargava
          constants), labels}
  maintenance_fiber_length_dependence: the Bhargava PiecewiseLinearFunction's points
  muscles: name -> max_isometric_force, optimal_fiber_length, max_contraction_velocity (L_opt/s),
          tendon_slack_length, pennation at optimum, minimum_activation
  body_mass (calcSystemMass), states: per state, per muscle: activation_state (the value set),
          activation (getActivation, clamped), excitation (getControl), fiber_length,
          normalized_fiber_length, fiber_velocity, normalized_fiber_velocity, active_fiber_force,
          passive_fiber_force, fiber_force, active_force_length_multiplier, force_velocity_
          multiplier, pennation angle, tendon force, muscle-tendon length and speed
  results: probe -> [state][TOTAL, BASAL, muscles...] (W)
  reimplementation: the formulas in NOTES.md re-evaluated here from the recorded inputs, the
          largest relative difference against OpenSim per probe family (|d| / max(|ref|, 1 W))
and summary.json (timings, counts, the reimplementation agreement).
"""

import argparse
import itertools
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import opensim_gait_common as C  # noqa: E402

osim = C.osim
np = C.np

UMB_FLAGS = ["use_Bhargava_recruitment_model", "include_negative_mechanical_work", "forbid_negative_total_power",
             "enforce_minimum_heat_rate_per_muscle"]
BHA_FLAGS = ["use_force_dependent_shortening_prop_constant", "include_negative_mechanical_work",
             "forbid_negative_total_power", "enforce_minimum_heat_rate_per_muscle"]
UMB_COMP = {"all": ("activation_maintenance_rate_on", "shortening_rate_on", "mechanical_work_rate_on"),
            "AM": ("activation_maintenance_rate_on",), "S": ("shortening_rate_on",), "W": ("mechanical_work_rate_on",)}
BHA_COMP = {"all": ("activation_rate_on", "maintenance_rate_on", "shortening_rate_on", "mechanical_work_rate_on"),
            "A": ("activation_rate_on",), "M": ("maintenance_rate_on",), "S": ("shortening_rate_on",),
            "W": ("mechanical_work_rate_on",)}


def set_bool(obj, prop, v):
    osim.PropertyHelper.setValueBool(bool(v), obj.getPropertyByName(prop))


def set_dbl(obj, prop, v):
    osim.PropertyHelper.setValueDouble(float(v), obj.getPropertyByName(prop))


def props(obj):
    out = {}
    for i in range(obj.getNumProperties()):
        p = obj.getPropertyByIndex(i)
        if p.isObjectProperty() or p.getName() in ("components",):
            continue
        out[p.getName()] = p.toString()
    return out


def probe_plan(muscles, rng):
    """[(name, class, flags dict, components tuple, basal, custom)]"""
    plan = []
    for family, flags, comps in (("U", UMB_FLAGS, UMB_COMP), ("B", BHA_FLAGS, BHA_COMP)):
        for bits in itertools.product([0, 1], repeat=len(flags)):
            fl = dict(zip(flags, bits))
            tag = "".join(str(b) for b in bits)
            for comp in comps:
                for basal in ((0, 1) if comp == "all" else (0,)):
                    plan.append((f"{family}_{tag}_{comp}_b{basal}", family, fl, comp, basal, False))
        default = {f: (1 if f in ("include_negative_mechanical_work", "forbid_negative_total_power",
                                  "enforce_minimum_heat_rate_per_muscle") or
                       (family == "U" and f == "use_Bhargava_recruitment_model") else 0) for f in flags}
        for comp in comps:
            plan.append((f"{family}_custom_{comp}_b{1 if comp == 'all' else 0}", family, default, comp,
                         1 if comp == "all" else 0, True))
    custom = {"ratio_slow_twitch_fibers": {m: float(rng.uniform(0.1, 0.9)) for m in muscles},
              "provided_muscle_mass": {m: float(rng.uniform(0.1, 1.5)) for k, m in enumerate(muscles) if k % 3 == 0},
              "aerobic_factor": 1.3, "basal_coefficient": 1.1, "basal_exponent": 0.9,
              "muscle_effort_scaling_factor": 0.8,
              "bhargava_constants": {"activation_constant_slow_twitch": 35.0, "activation_constant_fast_twitch": 140.0,
                                     "maintenance_constant_slow_twitch": 70.0, "maintenance_constant_fast_twitch": 120.0}}
    return plan, custom


def add_probes(model, plan, custom, muscles):
    made = []
    for name, family, fl, comp, basal, is_custom in plan:
        p = osim.Umberger2010MuscleMetabolicsProbe() if family == "U" else osim.Bhargava2004MuscleMetabolicsProbe()
        p.setName(name)
        comps = UMB_COMP if family == "U" else BHA_COMP
        for c in comps["all"]:
            set_bool(p, c, c in comps[comp])
        set_bool(p, "basal_rate_on", basal)
        for f, v in fl.items():
            set_bool(p, f, v)
        set_bool(p, "report_total_metabolics_only", False)
        if is_custom:
            if family == "U":
                set_dbl(p, "aerobic_factor", custom["aerobic_factor"])
            set_dbl(p, "basal_coefficient", custom["basal_coefficient"])
            set_dbl(p, "basal_exponent", custom["basal_exponent"])
            set_dbl(p, "muscle_effort_scaling_factor", custom["muscle_effort_scaling_factor"])
        for m in muscles:
            r = custom["ratio_slow_twitch_fibers"][m] if is_custom else 0.5
            if family == "U":
                if is_custom and m in custom["provided_muscle_mass"]:
                    p.addMuscle(m, r, custom["provided_muscle_mass"][m])
                else:
                    p.addMuscle(m, r)
            else:
                k = custom["bhargava_constants"] if is_custom else {
                    "activation_constant_slow_twitch": 40.0, "activation_constant_fast_twitch": 133.0,
                    "maintenance_constant_slow_twitch": 74.0, "maintenance_constant_fast_twitch": 111.0}
                args = (m, r, k["activation_constant_slow_twitch"], k["activation_constant_fast_twitch"],
                        k["maintenance_constant_slow_twitch"], k["maintenance_constant_fast_twitch"])
                if is_custom and m in custom["provided_muscle_mass"]:
                    p.addMuscle(*args, custom["provided_muscle_mass"][m])
                else:
                    p.addMuscle(*args)
        model.addProbe(p)
        made.append(name)
    return made


def param_set(p, xml_probe, muscles):
    """Every muscle's metabolic parameters as OpenSim holds them: the properties from the model
    file's XML (the Python bindings do not expose the parameter set's elements) and the muscle mass
    the probe uses (getMuscleMass); Bhargava's constants also through its getters."""
    out = {}
    for el in xml_probe.iter():
        if el.tag.endswith("MetabolicMuscleParameter") and el.get("name"):
            out[el.get("name")] = {c.tag: (c.text or "").strip() for c in el}
    for m in muscles:
        d = out.setdefault(m, {})
        d["muscle_mass_used"] = p.getMuscleMass(m)
        d.setdefault("ratio_slow_twitch_fibers", "0.5")
        if p.getConcreteClassName().startswith("Bhargava"):
            d["activation_constant_slow_twitch"] = p.getActivationConstantSlowTwitch(m)
            d["activation_constant_fast_twitch"] = p.getActivationConstantFastTwitch(m)
            d["maintenance_constant_slow_twitch"] = p.getMaintenanceConstantSlowTwitch(m)
            d["maintenance_constant_fast_twitch"] = p.getMaintenanceConstantFastTwitch(m)
    return out


def walk_frames(data):
    """q, u (model units, coordinate-set order) of the walk filtered at 6 Hz, at OpenSim's SO frames."""
    g10 = os.path.join(data, "gait10dof18musc")
    s = osim.Storage(os.path.join(g10, "subject01_walk_IK.mot"))
    s.pad(s.getSize() // 2)
    s.lowpassIIR(6.0)
    m = osim.Model(os.path.join(g10, "subject01.osim"))
    m.initSystem()
    m.getSimbodyEngine().convertDegreesToRadians(s)
    sp = osim.GCVSplineSet(5, s)
    return sp


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=C.DATA)
    ap.add_argument("--out")
    ap.add_argument("--states", type=int, default=150)
    ap.add_argument("--seed", type=int, default=36)
    ap.add_argument("--so-activations",
                    default=os.path.join(C.ORACLE, "opensim_gait_so", "g10_StaticOptimization_activation.sto"))
    a = ap.parse_args()
    out = C.out_dir(a.out, __file__)
    tim = C.Timings()
    rng = np.random.default_rng(a.seed)
    g10 = os.path.join(a.data, "gait10dof18musc")
    model_path = os.path.join(g10, "subject01.osim")
    C.timed_model_load(model_path, tim, "g10_model")

    t0 = time.perf_counter()
    model = osim.Model(model_path)
    muscles = [model.getMuscles().get(i).getName() for i in range(model.getMuscles().getSize())]
    plan, custom = probe_plan(muscles, rng)
    names = add_probes(model, plan, custom, muscles)
    model.finalizeConnections()
    s = model.initSystem()
    tim.t["build_model_with_probes_s"] = time.perf_counter() - t0
    ps = model.getProbeSet()
    probes = [(osim.Umberger2010MuscleMetabolicsProbe if n.startswith("U_") else
               osim.Bhargava2004MuscleMetabolicsProbe).safeDownCast(ps.get(n)) for n in names]
    cs = model.getCoordinateSet()
    coords = [cs.get(i).getName() for i in range(cs.getSize())]
    mtype = [cs.get(i).getMotionType() for i in range(cs.getSize())]
    mus = [osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(n)) for n in muscles]
    act_index = {}
    for k, m in enumerate(model.getActuators()):
        act_index[m.getName()] = k
    n_act = model.getActuators().getSize()
    body_mass = model.getMatterSubsystem().calcSystemMass(s)

    # walk frames (filtered IK) and the SO activations
    sp = walk_frames(a.data)
    so = None
    if os.path.isfile(a.so_activations):
        so = C.read_sto(a.so_activations)
    walk_t = so[0] if so is not None else np.linspace(0.5, 1.9, 85)

    def qu_at(t):
        q = [sp.get(c).calcValue(osim.Vector(1, float(t))) for c in coords]
        u = [sp.get(c).calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, float(t))) for c in coords]
        return np.array(q), np.array(u)

    states = []
    for k in range(a.states):
        q, _ = qu_at(rng.uniform(0.5, 1.9))
        q = q + rng.uniform(-0.15, 0.15, len(q)) * np.array([1.0 if t == 1 else 0.3 for t in mtype])
        u = rng.uniform(-4, 4, len(q)) * np.array([1.0 if t == 1 else 0.25 for t in mtype])
        act = rng.uniform(0.0, 1.0, len(muscles))
        exc = rng.uniform(0.0, 1.0, len(muscles))
        pick = rng.uniform(0, 1, len(muscles))
        exc[pick < 0.1] = 0.0
        exc[(pick >= 0.1) & (pick < 0.2)] = act[(pick >= 0.1) & (pick < 0.2)]
        lscale = rng.uniform(0.97, 1.03, len(muscles))
        lscale[rng.uniform(0, 1, len(muscles)) < 0.3] = 1.0
        states.append({"kind": "random", "q": q, "u": u, "activation": act, "excitation": exc, "lscale": lscale})
    if so is not None:
        t_so, lab_so, a_so, _ = so
        for i, t in enumerate(t_so):
            q, u = qu_at(t)
            act = np.array([a_so[i, lab_so.index(m)] for m in muscles])
            states.append({"kind": "walk_so", "time": float(t), "q": q, "u": u, "activation": act,
                           "excitation": act.copy(), "lscale": None})

    results = {n: [] for n in names}
    recorded = []
    t_probe = 0.0
    t_state = 0.0
    for st in states:
        a0 = time.perf_counter()
        for j, c in enumerate(coords):
            cs.get(c).setValue(s, float(st["q"][j]), False)
            cs.get(c).setSpeedValue(s, float(st["u"][j]))
        for k, m in enumerate(mus):
            m.setActivation(s, float(st["activation"][k]))
        model.equilibrateMuscles(s)
        if st["lscale"] is not None:
            for k, m in enumerate(mus):
                m.setFiberLength(s, float(st["lscale"][k] * m.getFiberLength(s)))
        model.realizeVelocity(s)
        ctrl = osim.Vector(n_act, 0.0)
        for k, mname in enumerate(muscles):
            ctrl.set(act_index[mname], float(st["excitation"][k]))
        model.setControls(s, ctrl)
        model.realizeDynamics(s)
        rec = {"kind": st["kind"], "q": st["q"].tolist(), "u": st["u"].tolist(), "muscles": {}}
        if "time" in st:
            rec["time"] = st["time"]
        for k, m in enumerate(mus):
            rec["muscles"][muscles[k]] = {
                "activation_state": float(m.getStateVariableValue(s, "activation")),
                "activation": m.getActivation(s), "excitation": m.getControl(s),
                "fiber_length": m.getFiberLength(s), "normalized_fiber_length": m.getNormalizedFiberLength(s),
                "fiber_velocity": m.getFiberVelocity(s), "normalized_fiber_velocity": m.getNormalizedFiberVelocity(s),
                "active_fiber_force": m.getActiveFiberForce(s), "passive_fiber_force": m.getPassiveFiberForce(s),
                "fiber_force": m.getFiberForce(s),
                "active_force_length_multiplier": m.getActiveForceLengthMultiplier(s),
                "force_velocity_multiplier": m.getForceVelocityMultiplier(s),
                "pennation_angle": m.getPennationAngle(s), "tendon_force": m.getTendonForce(s),
                "length": m.getLength(s), "lengthening_speed": m.getLengtheningSpeed(s)}
        b0 = time.perf_counter()
        t_state += b0 - a0
        for n, p in zip(names, probes):
            v = p.getProbeOutputs(s)
            results[n].append([v.get(i) for i in range(v.size())])
        t_probe += time.perf_counter() - b0
        recorded.append(rec)
    tim.t["set_states_and_read_inputs_s"] = t_state
    tim.t["probe_evaluations_s"] = t_probe
    n_eval = len(states) * len(names)
    us_per_eval = 1e6 * t_probe / n_eval

    # maintenance fibre-length dependence (Bhargava)
    pb = osim.Bhargava2004MuscleMetabolicsProbe.safeDownCast(ps.get(next(n for n in names if n.startswith("B_"))))
    plf = osim.PiecewiseLinearFunction.safeDownCast(pb.get_normalized_fiber_length_dependence_on_maintenance_rate())
    plf_pts = [[plf.getX(i), plf.getY(i)] for i in range(plf.getSize())]

    model_file = os.path.join(out, "subject01_metabolic_probes.osim")
    model.printToXML(model_file)
    import xml.etree.ElementTree as ET
    xml_probes = {el.get("name"): el for el in ET.parse(model_file).getroot().iter()
                  if el.tag.endswith("MuscleMetabolicsProbe") and el.get("name")}
    probe_info = {}
    for n, p, pl in zip(names, probes, plan):
        probe_info[n] = {"class": p.getConcreteClassName(), "options": props(p), "components": pl[3],
                         "flags": pl[2], "basal": pl[4], "custom": pl[5],
                         "labels": [p.getProbeOutputLabels().get(i) for i in range(p.getProbeOutputLabels().getSize())],
                         "muscle_parameters": param_set(p, xml_probes[n], muscles)}
    mus_info = {n: {"max_isometric_force": m.getMaxIsometricForce(), "optimal_fiber_length": m.getOptimalFiberLength(),
                    "max_contraction_velocity": m.getMaxContractionVelocity(),
                    "tendon_slack_length": m.getTendonSlackLength(),
                    "pennation_angle_at_optimal": m.getPennationAngleAtOptimalFiberLength(),
                    "minimum_activation": m.getMinimumActivation(), "fiber_damping": m.getFiberDamping()}
                for n, m in zip(muscles, mus)}

    check = reimplement(probe_info, recorded, results, muscles, mus_info, body_mass, plf_pts)
    doc = {"machine": C.machine(), "model": model_path, "seed": a.seed, "body_mass": body_mass,
           "coordinates": coords, "muscle_names": muscles, "muscles": mus_info, "custom_parameters": custom,
           "maintenance_fiber_length_dependence": plf_pts, "probes": probe_info, "states": recorded,
           "results": results, "reimplementation": check}
    C.write_json(os.path.join(out, "metabolics.json"), doc)
    summary = {"machine": C.machine(), "states": len(states),
               "states_random": sum(1 for x in states if x["kind"] == "random"),
               "states_walk_so": sum(1 for x in states if x["kind"] == "walk_so"), "probes": len(names),
               "probe_evaluations": n_eval, "us_per_probe_evaluation": us_per_eval, "reimplementation": check}
    summary["timings"] = tim.finish()
    C.write_json(os.path.join(out, "summary.json"), summary)
    fv = np.array([mm["fiber_velocity"] for r in recorded for mm in r["muscles"].values()])
    ln = np.array([mm["normalized_fiber_length"] for r in recorded for mm in r["muscles"].values()])
    print(f"{len(states)} states ({summary['states_random']} random, {summary['states_walk_so']} walk/SO) x "
          f"{len(muscles)} muscles x {len(names)} probes: {n_eval} probe evaluations in {C.fmt_s(t_probe)} "
          f"({us_per_eval:.0f} us each)")
    print(f"  fibre velocity {fv.min():.3f}..{fv.max():.3f} m/s ({(fv > 0).mean() * 100:.0f} % lengthening), "
          f"normalised fibre length {ln.min():.3f}..{ln.max():.3f}")
    print(f"  reimplementation from the recorded inputs vs OpenSim: " +
          ", ".join(f"{k} {v:.1e}" for k, v in check["worst_rel_by_family"].items()))
    C.print_timings(summary["timings"])
    print(f"wrote {out}")


# ----------------------------------------------------------------------------- reimplementation
def plf_eval(pts, x):
    """OpenSim PiecewiseLinearFunction: linear between points, linear extrapolation of the end segments."""
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts]
    if x <= xs[0]:
        k = 0
    elif x >= xs[-1]:
        k = len(xs) - 2
    else:
        k = max(i for i in range(len(xs) - 1) if xs[i] <= x)
    return ys[k] + (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]) * (x - xs[k])


def umberger(opt, mm, x, mass, s_eff, aerobic):
    a = s_eff * x["activation"]
    e = s_eff * x["excitation"]
    f_act = s_eff * x["active_fiber_force"]
    ln = x["normalized_fiber_length"]
    v = x["fiber_velocity"]
    vn = v / mm["optimal_fiber_length"]
    vmax = mm["max_contraction_velocity"]
    A = e if e > a else (e + a) / 2
    f_iso = x["active_force_length_multiplier"]
    r = mm["ratio"]
    if opt["use_Bhargava_recruitment_model"]:
        us = r * math.sin(0.5 * math.pi * e)
        uf = (1 - r) * (1 - math.cos(0.5 * math.pi * e))
        r = 1.0 if e == 0 else us / (us + uf)
    forbid = opt["forbid_negative_total_power"]
    am = s = w = 0.0
    if forbid or opt["activation_maintenance_rate_on"]:
        un = 128 * (1 - r) + 25
        am = aerobic * A ** 0.6 * (un if ln <= 1.0 else 0.4 * un + 0.6 * un * f_iso)
    if forbid or opt["shortening_rate_on"]:
        a_ft = 153 / vmax
        a_st = 100 / (vmax / 2.5)
        if vn <= 0:
            st = min(-a_st * vn, 100.0)
            s = aerobic * A ** 2 * (st * r - a_ft * vn * (1 - r))
        else:
            s = aerobic * A * ((4.0 if opt["include_negative_mechanical_work"] else 0.3) * a_st * vn)
        if ln > 1.0:
            s *= f_iso
    f_act = max(f_act, 0.0)
    if forbid or opt["mechanical_work_rate_on"]:
        w = (-f_act * v if (opt["include_negative_mechanical_work"] or v <= 0) else 0.0) / mass
    if forbid and am + s + w < 0:
        s -= am + s + w
    heat = am + s
    if (opt["enforce_minimum_heat_rate_per_muscle"] and heat < 1.0 and opt["activation_maintenance_rate_on"]
            and opt["shortening_rate_on"]):
        heat = 1.0
    edot = 0.0
    if opt["activation_maintenance_rate_on"] and opt["shortening_rate_on"]:
        edot += heat
    else:
        edot += (am if opt["activation_maintenance_rate_on"] else 0.0) + (s if opt["shortening_rate_on"] else 0.0)
    if opt["mechanical_work_rate_on"]:
        edot += w
    return edot * mass


def bhargava(opt, mm, x, mass, s_eff, plf):
    a = s_eff * x["activation"]
    e = s_eff * x["excitation"]
    f_act = s_eff * x["active_fiber_force"]
    f_tot = f_act + x["passive_fiber_force"]
    ln = x["normalized_fiber_length"]
    v = x["fiber_velocity"]
    r = mm["ratio"]
    u_s = r * math.sin(math.pi / 2 * e)
    u_f = (1 - r) * (1 - math.cos(math.pi / 2 * e))
    f_iso = a * x["active_force_length_multiplier"] * mm["max_isometric_force"]
    forbid = opt["forbid_negative_total_power"]
    ad = md = sd = wd = 0.0
    if forbid or opt["activation_rate_on"]:
        ad = mass * (mm["act_st"] * u_s + mm["act_ft"] * u_f)
    if forbid or opt["maintenance_rate_on"]:
        md = mass * plf_eval(plf, ln) * (mm["mnt_st"] * u_s + mm["mnt_ft"] * u_f)
    if forbid or opt["shortening_rate_on"]:
        if opt["use_force_dependent_shortening_prop_constant"]:
            alpha = 0.16 * f_iso + 0.18 * f_tot if v <= 0 else 0.157 * f_tot
        else:
            alpha = 0.25 * f_tot if v <= 0 else 0.0
        sd = -alpha * v
    if forbid or opt["mechanical_work_rate_on"]:
        wd = -f_act * v if (opt["include_negative_mechanical_work"] or v <= 0) else 0.0
    if forbid and ad + md + sd + wd < 0:
        sd -= ad + md + sd + wd
    heat = ad + md + sd
    if (opt["enforce_minimum_heat_rate_per_muscle"] and heat < 1.0 * mass and opt["activation_rate_on"]
            and opt["maintenance_rate_on"] and opt["shortening_rate_on"]):
        heat = 1.0 * mass
    edot = 0.0
    if opt["activation_rate_on"] and opt["maintenance_rate_on"] and opt["shortening_rate_on"]:
        edot += heat
    else:
        edot += ((ad if opt["activation_rate_on"] else 0.0) + (md if opt["maintenance_rate_on"] else 0.0) +
                 (sd if opt["shortening_rate_on"] else 0.0))
    if opt["mechanical_work_rate_on"]:
        edot += wd
    return edot


def reimplement(probe_info, recorded, results, muscles, mus_info, body_mass, plf):
    worst = {}
    worst_where = {}
    for n, info in probe_info.items():
        o = info["options"]
        opt = {k: (o[k] == "true") for k in o if o[k] in ("true", "false")}
        fam = "umberger" if info["class"].startswith("Umberger") else "bhargava"
        s_eff = float(o["muscle_effort_scaling_factor"])
        basal = float(o["basal_coefficient"]) * body_mass ** float(o["basal_exponent"]) if opt["basal_rate_on"] else 0.0
        for si, rec in enumerate(recorded):
            ref = results[n][si]
            mine = [0.0, basal]
            for m in muscles:
                par = info["muscle_parameters"][m]
                mm = dict(mus_info[m])
                mm["ratio"] = float(par["ratio_slow_twitch_fibers"])
                mass = float(par["muscle_mass_used"])
                if fam == "umberger":
                    val = umberger(opt, mm, rec["muscles"][m], mass, s_eff, float(o["aerobic_factor"]))
                else:
                    for key, k2 in (("act_st", "activation_constant_slow_twitch"),
                                    ("act_ft", "activation_constant_fast_twitch"),
                                    ("mnt_st", "maintenance_constant_slow_twitch"),
                                    ("mnt_ft", "maintenance_constant_fast_twitch")):
                        mm[key] = float(par[k2])
                    val = bhargava(opt, mm, rec["muscles"][m], mass, s_eff, plf)
                mine.append(val)
            mine[0] = basal + sum(mine[2:])
            for k, (x, y) in enumerate(zip(mine, ref)):
                d = abs(x - y) / max(abs(y), 1.0)
                key = f"{fam}{'_custom' if info['custom'] else ''}"
                if d > worst.get(key, -1):
                    worst[key] = d
                    worst_where[key] = {"probe": n, "state": si, "output": info["labels"][k], "opensim": y, "mine": x}
    # the muscle mass rule
    mass_rule = 0.0
    for n, info in probe_info.items():
        if info["custom"]:
            continue
        for m in muscles:
            mm = mus_info[m]
            expect = mm["max_isometric_force"] / 0.25e6 * 1059.7 * mm["optimal_fiber_length"]
            mass_rule = max(mass_rule, abs(float(info["muscle_parameters"][m]["muscle_mass_used"]) - expect) / expect)
    cov = {"muscle_states": 0, "fiber_velocity_le_0": 0, "normalized_fiber_length_gt_1": 0,
           "excitation_gt_activation": 0, "excitation_eq_0": 0, "excitation_eq_activation": 0,
           "activation_state_below_minimum": 0, "umberger_slow_twitch_shortening_cap_100": 0}
    for rec in recorded:
        for m in muscles:
            x = rec["muscles"][m]
            cov["muscle_states"] += 1
            cov["fiber_velocity_le_0"] += x["fiber_velocity"] <= 0
            cov["normalized_fiber_length_gt_1"] += x["normalized_fiber_length"] > 1
            cov["excitation_gt_activation"] += x["excitation"] > x["activation"]
            cov["excitation_eq_0"] += x["excitation"] == 0
            cov["excitation_eq_activation"] += x["excitation"] == x["activation"]
            cov["activation_state_below_minimum"] += x["activation_state"] < mus_info[m]["minimum_activation"]
            vn = x["fiber_velocity"] / mus_info[m]["optimal_fiber_length"]
            cov["umberger_slow_twitch_shortening_cap_100"] += (
                vn <= 0 and -100 / (mus_info[m]["max_contraction_velocity"] / 2.5) * vn > 100)
    return {"worst_rel_by_family": worst, "where": worst_where, "coverage": cov,
            "muscle_mass_rule_Fmax_over_0.25MPa_x_1059.7_x_Lopt_max_rel_err": mass_rule}


if __name__ == "__main__":
    main()
