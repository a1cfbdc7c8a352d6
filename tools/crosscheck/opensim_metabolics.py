#!/usr/bin/env python3
"""Cross-check sinew's metabolic probes against OpenSim 4.6's on gait10dof18musc's muscles.

    python3 tools/crosscheck/opensim_metabolics.py [--states 60] [--seed 2718] [--model PATH] [--tol 1e-6]
    python3 tools/crosscheck/opensim_metabolics.py --oracle metabolics.json [--write-test-data OUT]

Default: OpenSim runs. The model (tests/data/opensim/gait10dof18musc/subject01.osim, 18
Millard2012EquilibriumMuscle) gets the probes of tools/crosscheck/opensim_gait_metabolics.py:
Umberger2010MuscleMetabolicsProbe and Bhargava2004MuscleMetabolicsProbe for every combination of
their four option flags, each with every term on (basal off and on) and each term alone, plus
"custom" probes (random slow-twitch ratios, provided masses, changed constants and factors): 185
probes. At fresh random muscle states (--states; q = the default pose + noise, random speeds,
activations and excitations, with 10 % of the excitations 0 and 10 % equal to the activation; the
fibres equilibrated, then 70 % of their lengths scaled by U(0.97, 1.03) so that the fibre velocity
takes either sign) every probe's outputs are read, with the inputs OpenSim used (getActivation,
getControl, getFiberLength, getFiberVelocity, getActiveFiberForce, getFiberForce,
getActiveForceLengthMultiplier).

--oracle FILE: OpenSim is not run; the states, parameters and outputs come from FILE (the
metabolics.json of opensim_gait_metabolics.py). --write-test-data OUT then writes the compact
subset that tests/suite/metabolics.rs checks (30 states, 6 of them per probe).

sinew evaluates the same probes at the recorded inputs (`cargo run --release --example
metabolics_dump`), and this prints the worst relative error |sinew - OpenSim| / max(|OpenSim|, 1e-9 W)
over every output (TOTAL, BASAL, each muscle) per model and per option set, with where it
occurs, the muscle masses against OpenSim's getMuscleMass, how many muscle states take each
branch of the models, and the time of one probe evaluation in both. Exit code 1 if any error
exceeds --tol.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
MODEL = os.path.join(ROOT, "tests", "data", "opensim", "gait10dof18musc", "subject01.osim")
FLOOR_W = 1e-9
BASE_KEYS = {"enabled", "probe_operation", "initial_conditions_for_integration", "gain",
             "report_total_metabolics_only"}
UMBERGER_KEYS = ["activation_maintenance_rate_on", "shortening_rate_on", "basal_rate_on", "mechanical_work_rate_on",
                 "enforce_minimum_heat_rate_per_muscle", "aerobic_factor", "basal_coefficient", "basal_exponent",
                 "muscle_effort_scaling_factor", "use_Bhargava_recruitment_model",
                 "include_negative_mechanical_work", "forbid_negative_total_power"]
BHARGAVA_KEYS = ["activation_rate_on", "maintenance_rate_on", "shortening_rate_on", "basal_rate_on",
                 "mechanical_work_rate_on", "enforce_minimum_heat_rate_per_muscle",
                 "use_force_dependent_shortening_prop_constant", "basal_coefficient", "basal_exponent",
                 "muscle_effort_scaling_factor", "include_negative_mechanical_work", "forbid_negative_total_power"]
BHARGAVA_CONSTANTS = ["activation_constant_slow_twitch", "activation_constant_fast_twitch",
                      "maintenance_constant_slow_twitch", "maintenance_constant_fast_twitch"]


# ----------------------------------------------------------------------------- OpenSim -> sinew
def settings(info, plf):
    """sinew's settings (model layer JSON) from a probe's OpenSim properties."""
    o = dict(info["options"])
    umberger = info["class"].startswith("Umberger")
    keys = UMBERGER_KEYS if umberger else BHARGAVA_KEYS
    if o.get("probe_operation", "value") != "value" or float(o.get("gain", "1")) != 1.0:
        sys.exit(f"probe with operation {o.get('probe_operation')} / gain {o.get('gain')}: not a rate")
    unknown = set(o) - BASE_KEYS - set(keys) - {"normalized_fiber_length_dependence_on_maintenance_rate"}
    if unknown:
        sys.exit(f"{info['class']} has properties this check does not know: {sorted(unknown)}")
    out = {"model": "umberger2010" if umberger else "bhargava2004"}
    for k in keys:
        v = o[k]
        out[k.lower() if k == "use_Bhargava_recruitment_model" else k] = (v == "true") if v in ("true", "false") \
            else float(v)
    if not umberger:
        out["normalized_fiber_length_dependence_on_maintenance_rate"] = plf
    return out


def parameters(info, muscles):
    """Each muscle's sinew MuscleParameters from the probe's OpenSim parameter set."""
    out = []
    for m in muscles:
        p = info["muscle_parameters"][m]
        q = {"ratio_slow_twitch_fibers": float(p.get("ratio_slow_twitch_fibers", 0.5))}
        if str(p.get("use_provided_muscle_mass", "false")) == "true":
            q["provided_muscle_mass"] = float(p["provided_muscle_mass"])
        for k in ("specific_tension", "density"):
            if k in p:
                q[k] = float(p[k])
        for k in BHARGAVA_CONSTANTS:
            if k in p:
                q[k] = float(p[k])
        out.append(q)
    return out


def muscle_state(x):
    return {"excitation": x["excitation"], "activation": x["activation"], "fibre_length_m": x["fiber_length"],
            "fibre_velocity_m_per_s": x["fiber_velocity"], "active_fibre_force_n": x["active_fiber_force"],
            "fibre_force_n": x["fiber_force"], "active_force_length": x["active_force_length_multiplier"]}


def sinew_input(doc, state_indices, probe_names):
    muscles = doc["muscle_names"]
    return {
        "body_mass_kg": doc["body_mass"],
        "muscles": [{"name": m, "properties": {
            "f_max_n": doc["muscles"][m]["max_isometric_force"], "l_opt_m": doc["muscles"][m]["optimal_fiber_length"],
            "max_contraction_velocity_per_s": doc["muscles"][m]["max_contraction_velocity"]}} for m in muscles],
        "states": [[muscle_state(doc["states"][i]["muscles"][m]) for m in muscles] for i in state_indices],
        "probes": [{"name": n, "settings": settings(doc["probes"][n], doc["maintenance_fiber_length_dependence"]),
                    "parameters": parameters(doc["probes"][n], muscles)} for n in probe_names]}


def run_sinew(inp):
    out = subprocess.run(["cargo", "run", "--release", "--quiet", "--example", "metabolics_dump"], cwd=ROOT,
                         input=json.dumps(inp), capture_output=True, text=True)
    if out.returncode != 0:
        sys.stderr.write(out.stderr)
        sys.exit("metabolics_dump failed")
    return json.loads(out.stdout)


# ----------------------------------------------------------------------------- comparison
def option_set(name):
    """`U_0110` from `U_0110_all_b1`; `U_custom` for the custom probes."""
    return "_".join(name.split("_")[:2])


def coverage(doc):
    """How many muscle states take each branch of the models."""
    n = dict.fromkeys(["shortening", "lengthening", "l > L_opt", "e > a", "e = a", "e = 0", "Umberger cap"], 0)
    for st in doc["states"]:
        for m, x in st["muscles"].items():
            mm = doc["muscles"][m]
            vn = x["fiber_velocity"] / mm["optimal_fiber_length"]
            for k, c in zip(n, [vn <= 0, vn > 0, x["fiber_length"] > mm["optimal_fiber_length"],
                                x["excitation"] > x["activation"], x["excitation"] == x["activation"],
                                x["excitation"] == 0,
                                vn <= 0 and -100 / (mm["max_contraction_velocity"] / 2.5) * vn > 100]):
                n[k] += bool(c)
    return ", ".join(f"{k} {v}" for k, v in n.items())


def compare(doc, got, tol):
    muscles = doc["muscle_names"]
    print(f"muscle states by branch: {coverage(doc)}")
    worst = {}
    for n, res in got.items():
        info = doc["probes"][n]
        model = "umberger2010" if info["class"].startswith("Umberger") else "bhargava2004"
        labels = ["TOTAL", "BASAL"] + muscles
        for si, (mine, ref) in enumerate(zip(res["rates"], doc["results"][n])):
            for k, (x, y) in enumerate(zip(mine, ref)):
                e = abs(x - y) / max(abs(y), FLOOR_W)
                for key in (model, f"{model} {option_set(n)}"):
                    if e > worst.get(key, (-1,))[0]:
                        worst[key] = (e, n, si, labels[k], y, x)
        for m, mass in zip(muscles, res["muscle_mass_kg"]):
            ref = info["muscle_parameters"][m]["muscle_mass_used"]
            e = abs(mass - ref) / ref
            if e > worst.get("muscle mass", (-1,))[0]:
                worst["muscle mass"] = (e, n, -1, m, ref, mass)
    n_out = sum(len(r) * len(r[0]) for r in (g["rates"] for g in got.values()))
    print(f"{len(got)} probes, {n_out} outputs; error = |sinew - OpenSim| / max(|OpenSim|, {FLOOR_W:g} W)")
    print(f"{'':22} {'worst':>9}  where")
    failed = False
    for key in sorted(worst, key=lambda k: (k.count(" "), k)):
        e, n, si, lab, y, x = worst[key]
        where = f"{n} state {si} {lab}: OpenSim {y:.17g}, sinew {x:.17g}" if si >= 0 else \
            f"{n} {lab}: OpenSim {y:.17g} kg, sinew {x:.17g} kg"
        print(f"{key:22} {e:9.2e}  {where}")
        failed |= e > tol
    if failed:
        print(f"FAILED: an error exceeds {tol:g}")
    return failed


# ----------------------------------------------------------------------------- OpenSim run
def opensim_doc(model_path, n_states, seed):
    """Build the model with the probes, draw fresh states, and record what OpenSim computes, in the
    layout of opensim_gait_metabolics.py's metabolics.json."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import numpy as np
    import opensim as osim
    import opensim_gait_metabolics as G
    osim.Logger.setLevelString("error")
    osim.Logger.removeFileSink()
    rng = np.random.default_rng(seed)
    model = osim.Model(model_path)
    muscles = [model.getMuscles().get(i).getName() for i in range(model.getMuscles().getSize())]
    plan, custom = G.probe_plan(muscles, rng)
    names = G.add_probes(model, plan, custom, muscles)
    model.finalizeConnections()
    s = model.initSystem()
    ps = model.getProbeSet()
    probes = [(osim.Umberger2010MuscleMetabolicsProbe if n.startswith("U_") else
               osim.Bhargava2004MuscleMetabolicsProbe).safeDownCast(ps.get(n)) for n in names]
    mus = [osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(m)) for m in muscles]
    cs = model.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    act_index = {model.getActuators().get(k).getName(): k for k in range(model.getActuators().getSize())}
    n_act = model.getActuators().getSize()
    pb = next(p for n, p in zip(names, probes) if n.startswith("B_"))
    plf = osim.PiecewiseLinearFunction.safeDownCast(pb.get_normalized_fiber_length_dependence_on_maintenance_rate())
    doc = {"body_mass": model.getMatterSubsystem().calcSystemMass(s), "muscle_names": muscles,
           "maintenance_fiber_length_dependence": [[plf.getX(i), plf.getY(i)] for i in range(plf.getSize())],
           "muscles": {m: {"max_isometric_force": x.getMaxIsometricForce(),
                           "optimal_fiber_length": x.getOptimalFiberLength(),
                           "max_contraction_velocity": x.getMaxContractionVelocity()} for m, x in zip(muscles, mus)},
           "probes": {}, "states": [], "results": {n: [] for n in names}}
    for n, p, (_, family, _, _, _, is_custom) in zip(names, probes, plan):
        mp = {}
        for m in muscles:
            d = {"ratio_slow_twitch_fibers": custom["ratio_slow_twitch_fibers"][m] if is_custom else 0.5,
                 "muscle_mass_used": p.getMuscleMass(m)}
            if is_custom and m in custom["provided_muscle_mass"]:
                d.update(use_provided_muscle_mass="true", provided_muscle_mass=custom["provided_muscle_mass"][m])
            if family == "B":
                for k in BHARGAVA_CONSTANTS:
                    d[k] = getattr(p, "get" + "".join(w.capitalize() for w in k.split("_")))(m)
            mp[m] = d
        doc["probes"][n] = {"class": p.getConcreteClassName(), "options": G.props(p), "muscle_parameters": mp}
    seconds = 0.0
    for _ in range(n_states):
        for c in coords:
            rotational = c.getMotionType() == 1
            c.setValue(s, c.getDefaultValue() + rng.uniform(-0.4, 0.4) * (1.0 if rotational else 0.25), False)
            c.setSpeedValue(s, rng.uniform(-4, 4) * (1.0 if rotational else 0.25))
        act = rng.uniform(0.0, 1.0, len(mus))
        exc = rng.uniform(0.0, 1.0, len(mus))
        pick = rng.uniform(0.0, 1.0, len(mus))
        exc[pick < 0.1] = 0.0
        same = (pick >= 0.1) & (pick < 0.2)
        exc[same] = act[same]
        for m, a in zip(mus, act):
            m.setActivation(s, float(a))
        model.equilibrateMuscles(s)
        for m in mus:
            if rng.uniform() < 0.7:
                m.setFiberLength(s, float(rng.uniform(0.97, 1.03) * m.getFiberLength(s)))
        model.realizeVelocity(s)
        ctrl = osim.Vector(n_act, 0.0)
        for m, e in zip(muscles, exc):
            ctrl.set(act_index[m], float(e))
        model.setControls(s, ctrl)
        model.realizeDynamics(s)
        doc["states"].append({"muscles": {n: {
            "activation": x.getActivation(s), "excitation": x.getControl(s), "fiber_length": x.getFiberLength(s),
            "fiber_velocity": x.getFiberVelocity(s), "active_fiber_force": x.getActiveFiberForce(s),
            "fiber_force": x.getFiberForce(s), "active_force_length_multiplier": x.getActiveForceLengthMultiplier(s)}
            for n, x in zip(muscles, mus)}})
        clock = time.perf_counter()
        outputs = [p.getProbeOutputs(s) for p in probes]
        seconds += time.perf_counter() - clock
        for n, v in zip(names, outputs):
            doc["results"][n].append([v.get(i) for i in range(v.size())])
    doc["us_per_probe_evaluation"] = 1e6 * seconds / (n_states * len(probes))
    return doc


# ----------------------------------------------------------------------------- test data
def pick_states(doc, n_random=22, n_walk=8):
    """States that cover the models' branches: greedy on the rare muscle-state conditions."""
    def conditions(st):
        c = set()
        for m, x in st["muscles"].items():
            mm = doc["muscles"][m]
            vn = x["fiber_velocity"] / mm["optimal_fiber_length"]
            ln = x["fiber_length"] / mm["optimal_fiber_length"]
            flags = {"short": vn <= 0, "long": ln > 1, "e>a": x["excitation"] > x["activation"],
                     "e=0": x["excitation"] == 0, "e=a": x["excitation"] == x["activation"],
                     "cap": vn <= 0 and 250.0 / mm["max_contraction_velocity"] * -vn > 100,
                     "l>1.5": ln > 1.5, "l<0.5": ln < 0.5}
            c |= {(m, k) for k, v in flags.items() if v}
        return c
    chosen = []
    for kind, count in (("random", n_random), ("walk_so", n_walk)):
        pool = [i for i, st in enumerate(doc["states"]) if st.get("kind", "random") == kind]
        covered = set()
        for _ in range(min(count, len(pool))):
            best = max(pool, key=lambda i: (len(conditions(doc["states"][i]) - covered), -i))
            covered |= conditions(doc["states"][best])
            pool.remove(best)
            chosen.append(best)
    # interleave the walk frames among the random states, so that every probe's block has both
    walk = chosen[n_random:]
    rand = chosen[:n_random]
    order = []
    while rand or walk:
        order += rand[:3] + walk[:1]
        rand, walk = rand[3:], walk[1:]
    return order


def write_test_data(doc, path, per_probe=6):
    order = pick_states(doc)
    names = list(doc["probes"])
    inp = sinew_input(doc, order, [])
    probes = []
    for k, n in enumerate(names):
        idx = sorted({(k * per_probe + j) % len(order) for j in range(per_probe)})
        p = sinew_input(doc, [], [n])["probes"][0]
        if not doc["probes"][n].get("custom", False):
            del p["parameters"]   # OpenSim's defaults: 0.5, computed mass, default constants
        p["expected"] = [[i] + doc["results"][n][order[i]] for i in idx]
        probes.append(p)
    masses = [doc["probes"][names[0]]["muscle_parameters"][m]["muscle_mass_used"] for m in doc["muscle_names"]]
    out = {"source": "OpenSim 4.6 (opensim-org, pip package 4.6) Umberger2010MuscleMetabolicsProbe and "
                     "Bhargava2004MuscleMetabolicsProbe on the 18 muscles of OpenSim's gait10dof18musc model "
                     "(subject01.osim), written by tools/crosscheck/opensim_gait_metabolics.py; subset by "
                     "tools/crosscheck/opensim_metabolics.py --write-test-data",
           "oracle_state_indices": order, "muscle_mass_used": masses, **inp, "probes": probes}
    with open(path, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    n_exp = sum(len(p["expected"]) for p in probes)
    print(f"wrote {path}: {len(order)} states, {len(probes)} probes, {n_exp} probe-states "
          f"({os.path.getsize(path) / 1024:.0f} KiB)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=MODEL)
    ap.add_argument("--states", type=int, default=60)
    ap.add_argument("--seed", type=int, default=2718)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--oracle", help="metabolics.json of opensim_gait_metabolics.py (OpenSim is not run)")
    ap.add_argument("--write-test-data", help="with --oracle: write the compact subset for tests/suite")
    a = ap.parse_args()
    if a.oracle:
        with open(a.oracle) as f:
            doc = json.load(f)
        print(f"OpenSim 4.6 outputs from {a.oracle}: {len(doc['states'])} states")
    else:
        doc = opensim_doc(a.model, a.states, a.seed)
        print(f"OpenSim 4.6 probes on {a.model}: {a.states} fresh random states (seed {a.seed})")
    if a.write_test_data:
        write_test_data(doc, a.write_test_data)
    out = run_sinew(sinew_input(doc, range(len(doc["states"])), list(doc["probes"])))
    failed = compare(doc, out["probes"], a.tol)
    timing = f", OpenSim {doc['us_per_probe_evaluation']:.0f} µs (getProbeOutputs from Python)" \
        if "us_per_probe_evaluation" in doc else ""
    print(f"one probe at one state ({len(doc['muscle_names'])} muscles): sinew {out['us_per_probe_evaluation']:.2f} µs"
          f"{timing}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
