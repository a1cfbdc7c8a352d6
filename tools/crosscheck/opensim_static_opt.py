#!/usr/bin/env python3
"""Cross-check sinew's static optimisation against OpenSim 4.6's StaticOptimization.

Two modes.

1. A sinew problem (`problems/shoulder_thelen.json`), held at one posture:

    python3 tools/crosscheck/opensim_static_opt.py problems/shoulder_thelen.json [--q-deg 50,27,-45]

   The script builds the equivalent OpenSim model from the problem file (one massless frame
   body per joint, moved by a PinJoint / SliderJoint whose Z / X axis is turned onto the
   sinew axis, or a WeldJoint; the sinew bodies welded to their joint's frame with their
   mass, centre of mass and inertia; gravity; each muscle a Thelen2003Muscle,
   DeGrooteFregly2016Muscle or Millard2012EquilibriumMuscle with the problem's parameters
   and fixed path points). It first checks that this model is the same as sinew's at the
   posture and at random states: M(q) (calcM), g(q) (InverseDynamicsSolver at rest, muscles
   off), muscle lengths and moment arms (computeMomentArm) against `sinew inspect --json`
   (tolerance 1e-9 relative for M and g, 1e-9 m for lengths and moment arms). Then it runs
   OpenSim's AnalyzeTool with a StaticOptimization analysis (activation exponent 2, muscle
   physiology on, model force set, convergence 1e-10) on a constant motion at the posture
   (so q̇ = q̈ = 0 and τ = g(q)) and compares the activations with the `static_opt` object of
   `sinew inspect --json` at the same posture.

2. An OpenSim model and motion against an activation table written by sinew:

    python3 tools/crosscheck/opensim_static_opt.py --osim arm26.osim --motion IK.mot \\
        --sinew-sto static_optimization_activation.sto [--lowpass-hz 6]

   The script runs OpenSim's StaticOptimization of the model along the motion (with the
   low-pass filter if given, as the AnalyzeTool applies it) and prints, per muscle, the RMS
   and the largest difference of the activations over the frames of the sinew table
   (OpenSim's result interpolated linearly at sinew's times, inside the common time span).

Both modes print max |Δa| and exit 1 when it exceeds --tol (default 0.03, the issue's bound;
in mode 2 the per-muscle RMS is checked against it as well), 2 when the models differ.
OpenSim's log is quieted with opensim.Logger.setLevelString("error").
"""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import opensim as osim

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
DEFAULT_SINEW = os.path.join(REPO, "target", "release", "sinew")
FRAME_MASS_KG = 1e-12


# --------------------------------------------------------------------------- rotations
def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], float)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def rot_xyz(o):
    """sinew's `orientation` (and OpenSim's): body-fixed X-Y-Z rotations, R = Rx Ry Rz."""
    o = o or [0.0, 0.0, 0.0]
    return rot("x", o[0]) @ rot("y", o[1]) @ rot("z", o[2])


def xyz_of(r):
    """Body-fixed X-Y-Z angles of rotation matrix r (inverse of rot_xyz away from gimbal lock)."""
    b = math.asin(max(-1.0, min(1.0, r[0, 2])))
    a = math.atan2(-r[1, 2], r[2, 2])
    c = math.atan2(-r[0, 1], r[0, 0])
    return [a, b, c]


def turn_onto(src, dst):
    """A rotation matrix taking unit vector src onto unit vector dst."""
    src = np.asarray(src, float) / np.linalg.norm(src)
    dst = np.asarray(dst, float) / np.linalg.norm(dst)
    v = np.cross(src, dst)
    c = float(src @ dst)
    if np.linalg.norm(v) < 1e-14:
        if c > 0:
            return np.eye(3)
        # Half turn about any axis orthogonal to src.
        perp = np.cross(src, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(src, [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return 2.0 * np.outer(perp, perp) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]], float)
    return np.eye(3) + k + k @ k / (1.0 + c)


def vec3(v):
    return osim.Vec3(float(v[0]), float(v[1]), float(v[2]))


# --------------------------------------------------------------------------- model
def muscle_params(prob, m):
    """The family and parameters of muscle spec m (muscle fields over muscle_defaults)."""
    d = prob.get("muscle_defaults", {})
    family = m.get("model", d.get("model", "authors"))
    block = m.get(family, d.get(family)) or {}
    v_max = m.get("v_max")
    if v_max is None:
        v_max = d.get("v_max_per_l_opt", 10.0) * m["l_opt"]
    return family, block, v_max


def make_muscle(prob, m):
    family, block, v_max = muscle_params(prob, m)
    name, f_max, l_opt, l_slack = m["name"], m["f_max"], m["l_opt"], m["l_slack"]
    penn = math.radians(m.get("pennation_deg") or 0.0)
    if family == "thelen2003":
        mu = osim.Thelen2003Muscle(name, f_max, l_opt, l_slack, penn)
        names = {"fmax_tendon_strain": "FmaxTendonStrain", "fmax_muscle_strain": "FmaxMuscleStrain",
                 "kshape_active": "KshapeActive", "kshape_passive": "KshapePassive", "af": "Af", "flen": "Flen",
                 "fv_linear_extrap_threshold": "fv_linear_extrap_threshold",
                 "minimum_activation": "minimum_activation"}
        for key, value in block.items():
            prop = names.get(key, key)
            osim.PropertyHelper.setValueDouble(float(value), mu.getPropertyByName(prop))
        # OpenSim requires min_control >= minimum_activation; a Thelen2003Muscle starts with
        # min_control = minimum_activation (0.01).
        mu.setMinControl(mu.get_minimum_activation())
    elif family == "degroote2016":
        mu = osim.DeGrooteFregly2016Muscle()
        mu.setName(name)
        mu.set_max_isometric_force(f_max)
        mu.set_optimal_fiber_length(l_opt)
        mu.set_tendon_slack_length(l_slack)
        mu.set_pennation_angle_at_optimal(penn)
        for key, value in block.items():
            if key == "minimum_activation":
                mu.setMinControl(float(value))
            elif key == "ignore_passive_fiber_force":
                mu.set_ignore_passive_fiber_force(bool(value))
            else:
                osim.PropertyHelper.setValueDouble(float(value), mu.getPropertyByName(key))
    elif family == "millard2012":
        mu = osim.Millard2012EquilibriumMuscle(name, f_max, l_opt, l_slack, penn)
        for key, value in block.items():
            if key in ("fiber_damping", "minimum_activation"):
                osim.PropertyHelper.setValueDouble(float(value), mu.getPropertyByName(key))
            elif key == "active_force_length" and set(value) <= {"minimum_value"}:
                # With fibre damping OpenSim replaces the curve's minimum value by 0 anyway.
                mu.upd_ActiveForceLengthCurve().setMinValue(float(value.get("minimum_value", 0.1)))
            else:
                raise SystemExit(f"{m['name']}: millard2012 parameter `{key}` is not supported by this script")
        mu.setMinControl(mu.get_minimum_activation())
    else:
        raise SystemExit(f"{m['name']}: family `{family}` has no OpenSim class (use thelen2003, degroote2016 "
                         f"or millard2012)")
    mu.set_max_contraction_velocity(v_max / l_opt)
    return mu


def build_model(prob):
    """The OpenSim model of sinew problem `prob` (see the module docs)."""
    model = osim.Model()
    model.setName(str(prob.get("name", "sinew")))
    model.setGravity(vec3(prob["gravity"]))
    ground = model.getGround()
    bodies = {b["name"]: b for b in prob["bodies"]}
    frame = {}  # sinew joint name -> OpenSim frame body
    coords = []
    prev = None

    def body_offset(b):
        return np.asarray(b.get("origin", [0, 0, 0]), float), rot_xyz(b.get("orientation"))

    for j in prob["joints"]:
        par = j.get("parent")
        if par is None:
            parent = frame[prev] if prev is not None else ground
            p_pos, p_rot = np.zeros(3), np.eye(3)
        elif par == "ground":
            parent, p_pos, p_rot = ground, np.zeros(3), np.eye(3)
        else:
            b = bodies[par]
            parent = frame[b["joint"]]
            p_pos, p_rot = body_offset(b)
        # sinew: the joint frame is `own` in the parent frame (after the parent body offset).
        own_pos = p_pos + p_rot @ np.asarray(j["origin"], float)
        own_rot = p_rot @ rot_xyz(j.get("orientation"))
        kind = j.get("kind", "revolute")
        # Simbody refuses massless bodies that end up terminal in its tree; a point mass of
        # FRAME_MASS_KG at the joint origin changes M and g by < 1e-12 relative.
        body = osim.Body(f"frame_{j['name']}", FRAME_MASS_KG, osim.Vec3(0), osim.Inertia(0, 0, 0))
        model.addBody(body)
        if kind == "fixed":
            joint = osim.WeldJoint(f"joint_{j['name']}", parent, vec3(own_pos), vec3(xyz_of(own_rot)), body,
                                   osim.Vec3(0), osim.Vec3(0))
        else:
            turn = turn_onto([0, 0, 1] if kind == "revolute" else [1, 0, 0], j["axis"])
            po, co = vec3(xyz_of(own_rot @ turn)), vec3(xyz_of(turn))
            cls = osim.PinJoint if kind == "revolute" else osim.SliderJoint
            joint = cls(f"joint_{j['name']}", parent, vec3(own_pos), po, body, osim.Vec3(0), co)
            joint.updCoordinate().setName(j["name"])
            coords.append(j["name"])
        model.addJoint(joint)
        frame[j["name"]] = body
        prev = j["name"]

    obody = {}
    for b in prob["bodies"]:
        it = b.get("inertia", {})
        inertia = osim.Inertia(it.get("ixx", 0.0), it.get("iyy", 0.0), it.get("izz", 0.0),
                               it.get("ixy", 0.0), it.get("ixz", 0.0), it.get("iyz", 0.0))
        body = osim.Body(b["name"], float(b["mass"]), vec3(b["com"]), inertia)
        model.addBody(body)
        pos, r = body_offset(b)
        model.addJoint(osim.WeldJoint(f"weld_{b['name']}", frame[b["joint"]], vec3(pos), vec3(xyz_of(r)), body,
                                      osim.Vec3(0), osim.Vec3(0)))
        obody[b["name"]] = body

    for m in prob.get("muscles", []):
        if "path" not in m:
            raise SystemExit(f"muscle {m.get('name')}: only path muscles can be built in OpenSim")
        mu = make_muscle(prob, m)
        for k, p in enumerate(m["path"]):
            where = ground if p["body"] == "ground" else obody[p["body"]]
            mu.addNewPathPoint(f"{m['name']}_p{k}", where, vec3(p["point"]))
        model.addForce(mu)
    model.finalizeConnections()
    return model, coords


# --------------------------------------------------------------------------- sinew
def sinew_inspect(exe, problem, q, qd=None):
    qd = np.zeros(len(q)) if qd is None else qd
    cmd = [exe, "inspect", problem, "--q", ",".join(repr(float(x)) for x in q),
           "--qd", ",".join(repr(float(x)) for x in qd), "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


# --------------------------------------------------------------------------- OpenSim
class Probe:
    """M(q), g(q), lengths and moment arms of an OpenSim model (muscles off for dynamics)."""

    def __init__(self, model, coords):
        self.model = osim.Model(model)
        fs = self.model.getForceSet()
        for i in range(fs.getSize()):
            fs.get(i).set_appliesForce(False)
        self.state = self.model.initSystem()
        self.cs = self.model.getCoordinateSet()
        self.coords = coords
        s = self.state
        self.uindex = []
        for n in coords:
            s.updU().setToZero()
            self.cs.get(n).setSpeedValue(s, 1.0)
            self.uindex.append(int(np.argmax([abs(s.getU().get(k)) for k in range(s.getNU())])))
        s.updU().setToZero()

    def at(self, q):
        s = self.state
        for n, x in zip(self.coords, q):
            self.cs.get(n).setValue(s, float(x), False)
            self.cs.get(n).setSpeedValue(s, 0.0)
        self.model.realizeAcceleration(s)
        mm = osim.Matrix()
        self.model.getMatterSubsystem().calcM(s, mm)
        nu = s.getNU()
        ix = self.uindex
        mass = np.array([[mm.get(ix[i], ix[j]) for j in range(len(ix))] for i in range(len(ix))])
        tau = osim.InverseDynamicsSolver(self.model).solve(s, osim.Vector(nu, 0.0))
        g = np.array([tau.get(ix[i]) for i in range(len(ix))])
        muscles = self.model.getMuscles()
        lengths, arms = [], []
        for i in range(muscles.getSize()):
            mu = muscles.get(i)
            lengths.append(mu.getLength(s))
            arms.append([mu.computeMomentArm(s, self.cs.get(n)) for n in self.coords])
        return mass, g, np.array(lengths), np.array(arms)


def check_model(model, coords, exe, problem, q0, n_random, seed):
    """Worst differences between the OpenSim model and sinew at q0 and random states."""
    probe = Probe(model, coords)
    rng = np.random.default_rng(seed)
    states = [np.asarray(q0, float)] + [np.asarray(q0, float) + rng.uniform(-0.5, 0.5, len(q0))
                                        for _ in range(n_random)]
    worst = {"mass_matrix": 0.0, "gravity": 0.0, "length": 0.0, "moment_arms": 0.0}
    for q in states:
        sj = sinew_inspect(exe, problem, q)
        if sj["coordinates"] != coords:
            raise SystemExit(f"coordinate order differs: sinew {sj['coordinates']} vs {coords}")
        mass, g, lengths, arms = probe.at(q)
        worst["mass_matrix"] = max(worst["mass_matrix"],
                                   np.abs(np.asarray(sj["mass_matrix"]) - mass).max() / max(np.abs(mass).max(), 1e-12))
        worst["gravity"] = max(worst["gravity"],
                               np.abs(np.asarray(sj["gravity"]) - g).max() / max(np.abs(g).max(), 1e-12))
        worst["length"] = max(worst["length"],
                              np.abs(np.array([m["length"] for m in sj["muscles"]]) - lengths).max())
        worst["moment_arms"] = max(worst["moment_arms"],
                                   np.abs(np.array([m["moment_arms"] for m in sj["muscles"]]) - arms).max())
    return worst, len(states)


def write_mot(path, coords, times, q_rad):
    """A .mot in degrees (every coordinate rotational here) with OpenSim 4 state paths."""
    with open(path, "w") as fh:
        fh.write(f"sinew_constant\nversion=1\nnRows={len(times)}\nnColumns={len(coords) + 1}\ninDegrees=yes\n"
                 "endheader\n")
        fh.write("time\t" + "\t".join(coords) + "\n")
        for t, q in zip(times, q_rad):
            fh.write(f"{t:.8f}\t" + "\t".join(f"{math.degrees(x):.12f}" for x in q) + "\n")


def run_opensim_so(model_path, motion, t0, t1, lowpass_hz, workdir, convergence=1e-10, max_iterations=1000):
    """OpenSim's AnalyzeTool + StaticOptimization (optimizer convergence `convergence` and at
    most `max_iterations`; OpenSim's defaults are 1e-4 and 100); returns (times, muscle names,
    activations, seconds)."""
    tool = osim.AnalyzeTool()
    tool.setName("so")
    tool.setModelFilename(model_path)
    tool.setCoordinatesFileName(motion)
    tool.setLowpassCutoffFrequency(lowpass_hz if lowpass_hz else -1.0)
    tool.setInitialTime(t0)
    tool.setFinalTime(t1)
    tool.setResultsDir(workdir)
    so = osim.StaticOptimization()
    so.setStartTime(t0)
    so.setEndTime(t1)
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(convergence)
    # A criterion left at its default is dropped from the printed setup (opensim_gait notes).
    so.getPropertyByName("optimizer_convergence_criterion").setValueIsDefault(False)
    so.setMaxIterations(max_iterations)
    so.getPropertyByName("optimizer_max_iterations").setValueIsDefault(False)
    tool.getAnalysisSet().cloneAndAppend(so)
    # Through a setup file, as the OpenSim GUI and command line run it (the tool then loads
    # the model and builds the states from the coordinates file itself).
    setup = os.path.join(workdir, "so_setup.xml")
    tool.printToXML(setup)
    tool = osim.AnalyzeTool(setup)
    import time
    start = time.perf_counter()
    tool.run()
    seconds = time.perf_counter() - start
    table = osim.TimeSeriesTable(os.path.join(workdir, "so_StaticOptimization_activation.sto"))
    names = list(table.getColumnLabels())
    times = np.array(table.getIndependentColumn())
    data = np.array([[table.getDependentColumn(n)[k] for n in names] for k in range(len(times))])
    return times, names, data, seconds


def read_sto(path):
    """(times, column names, data) of a .sto/.mot written by sinew or OpenSim."""
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    header = lines[k + 1].split("\t") if "\t" in lines[k + 1] else lines[k + 1].split()
    rows = np.array([[float(x) for x in line.split()] for line in lines[k + 2:] if line.strip()])
    return rows[:, 0], [h.strip() for h in header[1:]], rows[:, 1:]


# --------------------------------------------------------------------------- modes
def posture_mode(a):
    prob = json.load(open(a.problem))
    model, coords = build_model(prob)
    work = tempfile.mkdtemp(prefix="sinew_so_")
    try:
        model_path = os.path.join(work, "model.osim")
        model.printToXML(model_path)
        if a.q_deg:
            q0 = [math.radians(float(x)) for x in a.q_deg.split(",")]
        else:
            q0 = [math.radians(x) for x in prob["reference"]["target_deg"]]
        if len(q0) != len(coords):
            raise SystemExit(f"--q-deg: {len(coords)} values needed ({', '.join(coords)})")
        worst, n_states = check_model(model_path, coords, a.sinew, a.problem, q0, a.states, a.seed)
        tol = {"mass_matrix": 1e-9, "gravity": 1e-9, "length": 1e-9, "moment_arms": 1e-9}
        print(f"{a.problem}: the OpenSim model against `sinew inspect` at {n_states} states")
        same = True
        for key, err in worst.items():
            ok = err <= tol[key]
            same &= ok
            print(f"  {key:<12} worst {err:.3e} (tol {tol[key]:.0e}) {'ok' if ok else 'FAIL'}")
        if not same:
            print("the OpenSim model is not the sinew model; static optimisation not compared")
            return 2
        motion = os.path.join(work, "hold.mot")
        times = np.linspace(0.0, 1.0, 11)
        write_mot(motion, coords, times, [q0] * len(times))
        t, names, act, seconds = run_opensim_so(model_path, motion, 0.0, 1.0, None, work)
        mid = len(t) // 2
        ref = dict(zip(names, act[mid]))
        sj = sinew_inspect(a.sinew, a.problem, q0)["static_opt"]
        print(f"static optimisation at q = {np.round(np.degrees(q0), 3).tolist()} deg (OpenSim 4.6 at t = {t[mid]:.2f} s "
              f"of a constant motion; sinew status {sj['status']}, residual {sj['residual']:.1e} N·m)")
        print(f"  {'muscle':<10} {'OpenSim':>9} {'sinew':>9} {'Δa':>10}")
        worst_da = 0.0
        for mu in sj["muscles"]:
            da = mu["activation"] - ref[mu["name"]]
            worst_da = max(worst_da, abs(da))
            print(f"  {mu['name']:<10} {ref[mu['name']]:>9.5f} {mu['activation']:>9.5f} {da:>+10.2e}")
        spread = np.abs(act - act[mid]).max()
        print(f"max |Δa| = {worst_da:.3e} (tol {a.tol}); OpenSim's frames differ by at most {spread:.1e}")
        if a.timed_motion:
            time_along(a, model_path, coords, work)
        return 1 if worst_da > a.tol else 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


def time_along(a, model_path, coords, work):
    """OpenSim's StaticOptimization of the problem's model along `--timed-motion` (a .mot with
    the problem's coordinates, e.g. the motion.mot of `sinew simulate`), resampled every
    `--timed-step` s: prints the frames, the seconds, ms per frame and s per s of motion."""
    t_all, names, q_deg = read_sto(a.timed_motion)
    missing = [c for c in coords if c not in names]
    if missing:
        raise SystemExit(f"{a.timed_motion}: no column for the coordinates {missing}")
    if not t_all[-1] - t_all[0] >= a.timed_step:
        raise SystemExit(f"{a.timed_motion}: spans {t_all[-1] - t_all[0]} s, less than one --timed-step")
    grid = np.arange(t_all[0], t_all[-1] + 1e-9, a.timed_step)
    q = np.array([[math.radians(np.interp(t, t_all, q_deg[:, names.index(c)])) for c in coords] for t in grid])
    motion = os.path.join(work, "timed.mot")
    write_mot(motion, coords, grid, q)
    t, _, _, seconds = run_opensim_so(model_path, motion, float(grid[0]), float(grid[-1]), None, work)
    span = float(grid[-1] - grid[0])
    print(f"OpenSim 4.6 StaticOptimization of this model along {a.timed_motion} every {a.timed_step * 1e3:g} ms: "
          f"{len(t)} frames in {seconds:.3f} s ({1e3 * seconds / max(len(t), 1):.3f} ms per frame, "
          f"{seconds / span:.3f} s per s of motion)")
    end_to_end(a, seconds)


def end_to_end(a, opensim_seconds):
    """With `--sinew-seconds`: the whole sinew process (timed by the caller) against OpenSim's
    tool run alone (`AnalyzeTool.run()`: without the interpreter, `import opensim` and the
    model's loading, so the ratio is a lower bound of the end-to-end one)."""
    if a.sinew_seconds is None:
        return
    print(f"end to end: {a.sinew_label or 'sinew'} whole process {a.sinew_seconds:.4f} s; "
          f"OpenSim AnalyzeTool.run() {opensim_seconds:.3f} s: {opensim_seconds / a.sinew_seconds:.0f}x")


def motion_mode(a):
    if not a.sinew_sto:
        raise SystemExit("--osim and --motion need --sinew-sto FILE (sinew's static_optimization_activation.sto)")
    ts, s_names, s_act = read_sto(a.sinew_sto)
    work = tempfile.mkdtemp(prefix="sinew_so_")
    try:
        motion_t, _, _ = read_sto(a.motion)
        t0, t1 = float(motion_t[0]), float(motion_t[-1])
        t, names, act, seconds = run_opensim_so(os.path.abspath(a.osim), os.path.abspath(a.motion), t0, t1,
                                                a.lowpass_hz, work, a.convergence, a.max_iterations)
        missing = [n for n in s_names if n not in names]
        if missing:
            raise SystemExit(f"{a.sinew_sto}: columns {missing} are not muscles of {a.osim}")
        keep = (ts >= t[0] - 1e-9) & (ts <= t[-1] + 1e-9)
        print(f"{a.osim} along {a.motion}: OpenSim 4.6 StaticOptimization (convergence {a.convergence:g}, "
              f"at most {a.max_iterations} iterations), {len(t)} frames in {seconds:.2f} s "
              f"({1e3 * seconds / max(len(t), 1):.2f} ms per frame); sinew {a.sinew_sto}: {keep.sum()} frames compared")
        print(f"  {'muscle':<12} {'RMS Δa':>9} {'max |Δa|':>9}")
        worst_rms, worst_da = 0.0, 0.0
        for k, n in enumerate(s_names):
            ref = np.interp(ts[keep], t, act[:, names.index(n)])
            d = s_act[keep, k] - ref
            rms, mx = float(np.sqrt(np.mean(d ** 2))), float(np.abs(d).max())
            worst_rms, worst_da = max(worst_rms, rms), max(worst_da, mx)
            print(f"  {n:<12} {rms:>9.4f} {mx:>9.4f}")
        print(f"max |Δa| = {worst_da:.3e}, worst RMS = {worst_rms:.3e} (tol {a.tol} on the RMS per muscle)")
        end_to_end(a, seconds)
        return 1 if worst_rms > a.tol else 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("problem", nargs="?", help="sinew problem file (posture mode)")
    ap.add_argument("--q-deg", help="posture, comma separated degrees (default: the problem's step target)")
    ap.add_argument("--states", type=int, default=20, help="random states for the model check (posture mode)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--osim", help="OpenSim model (motion mode)")
    ap.add_argument("--motion", help="OpenSim motion .mot (motion mode)")
    ap.add_argument("--sinew-sto", help="sinew's activation table (motion mode)")
    ap.add_argument("--lowpass-hz", type=float, help="low-pass the motion as OpenSim's AnalyzeTool does (motion mode)")
    ap.add_argument("--timed-motion", help="posture mode: also time OpenSim's StaticOptimization along this .mot")
    ap.add_argument("--timed-step", type=float, default=0.01, help="resampling step of --timed-motion (s)")
    ap.add_argument("--sinew-seconds", type=float,
                    help="the whole sinew process that made the compared files (s, timed by the caller): "
                         "prints its ratio to OpenSim's tool run")
    ap.add_argument("--sinew-label", help="what --sinew-seconds timed (for the printed line)")
    ap.add_argument("--tol", type=float, default=0.03)
    ap.add_argument("--convergence", type=float, default=1e-10,
                    help="OpenSim's optimizer convergence criterion (its default is 1e-4; 1e-10 for the exact optimum)")
    ap.add_argument("--max-iterations", type=int, default=1000, help="OpenSim's optimizer iterations (its default is 100)")
    ap.add_argument("--sinew", default=DEFAULT_SINEW)
    a = ap.parse_args()
    if not (a.timed_step > 0 and math.isfinite(a.timed_step)):
        raise SystemExit(f"--timed-step: must be positive and finite, got {a.timed_step}")
    if a.sinew_seconds is not None and not (a.sinew_seconds > 0 and math.isfinite(a.sinew_seconds)):
        raise SystemExit(f"--sinew-seconds: must be positive and finite, got {a.sinew_seconds}")
    osim.Logger.setLevelString("error")
    if a.osim or a.motion:
        if a.timed_motion:
            raise SystemExit("--timed-motion belongs to the posture mode (a problem file), not to --osim/--motion")
        if not (a.osim and a.motion):
            raise SystemExit("motion mode needs both --osim and --motion")
        sys.exit(motion_mode(a))
    if not a.problem:
        raise SystemExit("give a problem file, or --osim, --motion and --sinew-sto")
    sys.exit(posture_mode(a))


if __name__ == "__main__":
    main()
