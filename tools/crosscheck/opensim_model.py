#!/usr/bin/env python3
"""Cross-check an imported OpenSim model against OpenSim itself (4.6, `pip install opensim`).

    python3 tools/crosscheck/opensim_model.py MODEL.osim PROBLEM.json --states 50 [--motion IK.mot]

PROBLEM.json is the output of `sinew import MODEL.osim`. At random states within the
coordinate ranges (and at every frame of the optional motion) the script compares
`sinew inspect --json` (release binary) with OpenSim:

  mass_matrix  M(q)       SimbodyMatterSubsystem.calcM, reduced to the independent
                          coordinates (J^T M J, J = dq_all/dq for coupled coordinates)
  gravity      g(q)       InverseDynamicsSolver at zero speed and acceleration (muscles off)
  coriolis_vs_opensim_M   where OpenSim's c disagrees with sinew's: the Coriolis term of OpenSim's
                          own M (Christoffel symbols by central differences, h = 1e-5), tol 1e-7;
                          a state where OpenSim's c is 100x farther from it than sinew's is
                          gated on this instead (OpenSim 4.6's inverse dynamics of a CustomJoint
                          whose three rotations follow one coordinate, Rajagopal2016's knees, is
                          not consistent with its M: opensim_c_vs_its_M, reported)
  coriolis     c(q, qd)   InverseDynamicsSolver at qd (minus g), with the coupled
                          coordinates' acceleration f''(q) qd^2 (J^T (M Jdot qd + c + g))
  length       L(q)       Muscle.getLength
  moment_arms  R(q)       Muscle.computeMomentArm per independent coordinate
  fd_arms      R(q)       -dL/dq by central differences of sinew's own lengths (first states;
                          fd_arms_wrap where OpenSim has a wrap active on the muscle)
  family_params           each muscle's curve family and its parameters against the OpenSim
                          muscle's own (Thelen2003Muscle.get_FmaxTendonStrain() etc.)

  osim_fd_arms R(q)       for every evaluation with a wrap active: OpenSim's own -dL/dq (central
                          differences of Muscle.getLength) against sinew's moment arms, and
                          OpenSim's computeMomentArm against OpenSim's own -dL/dq (how far
                          OpenSim's approximate wrap paths are from stationary; reported, not gated)

With a wrap active the worst errors are also printed per muscle and set of active wrap objects.
--skip-wrapped keeps the evaluations with a wrap active out of the pass/fail decision (they are
still measured and printed, marked "not gated").

Errors: M, c, g relative to the largest entry of OpenSim's value at that state (norm-wise
over the whole quantity); lengths and moment arms absolute (m). Tolerances (the issue's):
M, c, g 1e-9; length 1e-6 m without an active wrap, 2e-5 m with one; moment arms 1e-5 m,
1e-4 m while an ellipsoid wrap is active; fd_arms 1e-6 m. Prints the worst error per
quantity and exits 1 if any exceeds its tolerance.
"""

import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np
import opensim as osim

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
DEFAULT_SINEW = os.path.join(REPO, "target", "release", "sinew")


def sinew_inspect(exe, problem, q, qd):
    cmd = [exe, "inspect", problem, "--q", ",".join(repr(float(x)) for x in q),
           "--qd", ",".join(repr(float(x)) for x in qd), "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


class OsimModel:
    def __init__(self, path):
        osim.Logger.setLevelString("error")
        self.model = osim.Model(path)
        fs = self.model.getForceSet()
        for i in range(fs.getSize()):
            fs.get(i).set_appliesForce(False)
        self.state = self.model.initSystem()
        self.matter = self.model.getMatterSubsystem()
        self.coords = self.model.getCoordinateSet()
        self.names = [self.coords.get(i).getName() for i in range(self.coords.getSize())]
        # The q slot and the u slot (mobility) of every coordinate.
        s = self.state
        self.nq, self.nu = s.getNQ(), s.getNU()
        q0 = np.array([s.getQ().get(k) for k in range(self.nq)])
        self.uindex, self.qindex = {}, {}
        for nme in self.names:
            s.updU().setToZero()
            self.coords.get(nme).setSpeedValue(s, 1.0)
            u = np.array([s.getU().get(k) for k in range(self.nu)])
            self.uindex[nme] = int(np.argmax(np.abs(u)))
            c = self.coords.get(nme)
            v = c.getValue(s)
            c.setValue(s, v + 0.5, False)
            q = np.array([s.getQ().get(k) for k in range(self.nq)])
            self.qindex[nme] = int(np.argmax(np.abs(q - q0)))
            c.setValue(s, v, False)
        s.updU().setToZero()
        # Ball, free and ellipsoid joints: u is not qdot (u = N^-1 qdot); sinew's coordinates
        # are the Euler angles with their rates, so M, c, g, arms map through N^-1.
        self.model.realizePosition(s)
        self.n_identity = self.nq == self.nu and self._ninv_is_identity()
        # Couplers: dependent -> (independent, function, scale).
        self.couplers = {}
        cs = self.model.getConstraintSet()
        for i in range(cs.getSize()):
            c = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
            if c is None or not c.get_isEnforced():
                continue
            ind = c.getIndependentCoordinateNames().get(0)
            scale = osim.PropertyHelper.getValueDouble(c.getPropertyByName("scale_factor"))
            self.couplers[c.getDependentCoordinateName()] = (ind, c.getFunction(), scale)
        self.muscles = [self.model.getMuscles().get(i) for i in range(self.model.getMuscles().getSize())]

    def _vec(self, a):
        v = osim.Vector(len(a), 0.0)
        for i, x in enumerate(a):
            v.set(i, float(x))
        return v

    def _ninv(self, qdot):
        out = osim.Vector()
        self.matter.multiplyByNInv(self.state, False, self._vec(qdot), out)
        return np.array([out.get(i) for i in range(out.size())])

    def _ninv_is_identity(self):
        for k in range(self.nq):
            e = np.zeros(self.nq)
            e[k] = 1.0
            if np.abs(self._ninv(e) - e).max() > 0.0:
                return False
        return True

    def coupler(self, dep, x):
        ind, f, scale = self.couplers[dep]
        v = osim.Vector(1, x)
        d1 = f.calcDerivative(osim.StdVectorInt([0]), v)
        d2 = f.calcDerivative(osim.StdVectorInt([0, 0]), v)
        return scale * f.calcValue(v), scale * d1, scale * d2

    def set_state(self, names, q, qd):
        """Set the independent coordinates `names` to q, qd (and the coupled ones); return
        J = du/dqd_sinew (nu x n) and du/dt at zero sinew accelerations (nu)."""
        s = self.state
        for n, x in zip(names, q):
            self.coords.get(n).setValue(s, float(x), False)
        # dq_all/dq (q slots x n) and d2q_all/dt2 at zero accelerations.
        Jq = np.zeros((self.nq, len(names)))
        qdd = np.zeros(self.nq)
        for k, n in enumerate(names):
            Jq[self.qindex[n], k] = 1.0
        for dep, (ind, _, _) in self.couplers.items():
            k = names.index(ind)
            val, d1, d2 = self.coupler(dep, q[k])
            self.coords.get(dep).setValue(s, val, False)
            Jq[self.qindex[dep], k] = d1
            qdd[self.qindex[dep]] = d2 * qd[k] ** 2
        self.model.realizePosition(s)
        qdot = Jq @ np.asarray(qd, float)
        if self.n_identity:
            J = Jq
            u = qdot
            udot = qdd
        else:
            J = np.column_stack([self._ninv(Jq[:, k]) for k in range(len(names))])
            u = self._ninv(qdot)
        s.setU(self._vec(u))
        self.model.realizeVelocity(s)
        if not self.n_identity:
            # udot = N^-1 (qddot - Ndot u) at zero sinew accelerations.
            ndu = osim.Vector()
            self.matter.multiplyByNDot(s, False, self._vec(u), ndu)
            udot = self._ninv(qdd - np.array([ndu.get(i) for i in range(ndu.size())]))
        self.model.realizeAcceleration(s)
        return J, udot

    def dynamics(self, names, q, qd):
        s = self.state
        J, jdot_qd = self.set_state(names, q, qd)
        M = osim.Matrix()
        self.model.getMatterSubsystem().calcM(s, M)
        Mf = np.array([[M.get(i, j) for j in range(self.nu)] for i in range(self.nu)])
        ids = osim.InverseDynamicsSolver(self.model)
        ud = osim.Vector(self.nu, 0.0)
        for i in range(self.nu):
            ud.set(i, float(jdot_qd[i]))
        tau = ids.solve(s, ud)
        tau = np.array([tau.get(i) for i in range(tau.size())])
        # Gravity: zero speeds.
        J0, _ = self.set_state(names, q, np.zeros(len(q)))
        tg = ids.solve(s, osim.Vector(self.nu, 0.0))
        tg = np.array([tg.get(i) for i in range(tg.size())])
        Mr = J.T @ Mf @ J
        g = J0.T @ tg
        c = J.T @ tau - g
        return Mr, c, g

    def lengths_at(self, names, q, muscles):
        self.set_state(names, q, np.zeros(len(q)))
        return [self.muscles[i].getLength(self.state) for i in muscles]

    def muscles_at(self, names, q):
        s = self.state
        J, _ = self.set_state(names, q, np.zeros(len(q)))
        out = []
        for m in self.muscles:
            path = m.getGeometryPath()
            length = m.getLength(s)
            if self.n_identity:
                arms = [m.computeMomentArm(s, self.coords.get(n)) for n in names]
            else:
                # Per mobility, then to sinew's coordinates: r_q = J^T r_u.
                ru = np.zeros(self.nu)
                for n in self.names:
                    if n not in self.couplers:
                        ru[self.uindex[n]] = m.computeMomentArm(s, self.coords.get(n))
                arms = list(J.T @ ru)
            # Wrap state: OpenSim inserts two points per active wrap into the current path.
            cur = path.getCurrentPath(s)
            n_cur = cur.getSize()
            n_active = sum(1 for i in range(path.getPathPointSet().getSize())
                           if path.getPathPointSet().get(i).isActive(s))
            wrapped = n_cur > n_active
            ellipsoid = False
            wraps = []
            if wrapped:
                for i in range(n_cur):
                    pw = osim.PathWrapPoint.safeDownCast(cur.get(i))
                    if pw is None:
                        continue
                    if pw.getWrapObject().getName() not in wraps:
                        wraps.append(pw.getWrapObject().getName())
                    if osim.WrapEllipsoid.safeDownCast(pw.getWrapObject()) is not None:
                        ellipsoid = True
            out.append({"name": m.getName(), "length": length, "arms": np.array(arms),
                        "wrapped": wrapped, "ellipsoid": ellipsoid, "wraps": "+".join(wraps)})
        return out


def coriolis_from_mass_matrix(osm, names, q, qd, h=1e-5):
    """c_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k from central differences of
    OpenSim's M reduced to `names`: the Coriolis term M(q) determines (qdot = u)."""
    n = len(q)
    dM = []
    for k in range(n):
        qp, qm = np.array(q, float), np.array(q, float)
        qp[k] += h
        qm[k] -= h
        dM.append((osm.dynamics(names, qp, qd)[0] - osm.dynamics(names, qm, qd)[0]) / (2 * h))
    return np.array([sum((dM[k][i, j] - 0.5 * dM[i][j, k]) * qd[j] * qd[k] for j in range(n) for k in range(n))
                     for i in range(n)])


FAMILY_PARAMS = {
    "thelen2003": ("Thelen2003Muscle", ["FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive",
                                        "Af", "Flen", "fv_linear_extrap_threshold", "minimum_activation"]),
    "degroote2016": ("DeGrooteFregly2016Muscle", ["tendon_strain_at_one_norm_force",
                                                  "passive_fiber_strain_at_one_norm_force",
                                                  "active_force_width_scale", "fiber_damping"]),
    "millard2012": ("Millard2012EquilibriumMuscle", ["fiber_damping", "minimum_activation"]),
    "schutte1993": ("Schutte1993Muscle_Deprecated", ["time_scale", "activation1", "activation2", "damping"]),
}
THELEN_FIELDS = {"FmaxTendonStrain": "fmax_tendon_strain", "FmaxMuscleStrain": "fmax_muscle_strain",
                 "KshapeActive": "kshape_active", "KshapePassive": "kshape_passive", "Af": "af", "Flen": "flen"}


def check_families(prob, osm):
    """Largest relative difference between each imported muscle's family parameters and
    OpenSim's own values for that muscle (after initSystem), and the muscle it occurs at."""
    worst = (0.0, None)
    for spec, m in zip(prob["muscles"], osm.muscles):
        family = spec.get("model")
        if family not in FAMILY_PARAMS:
            raise SystemExit(f"{spec['name']}: imported as `{family}`, expected an OpenSim family")
        cls, props = FAMILY_PARAMS[family]
        if m.getConcreteClassName() != cls:
            raise SystemExit(f"{spec['name']}: OpenSim class {m.getConcreteClassName()} imported as `{family}`")
        if family == "schutte1993":
            # The class has no Python binding: its properties by name.
            worst = max(worst, check_schutte(spec, m, props), key=lambda w: (w[0], w[1] is not None))
            continue
        mm = getattr(osim, cls).safeDownCast(m)
        for prop in props:
            ref = getattr(mm, "get_" + prop)()
            mine = spec[family][THELEN_FIELDS.get(prop, prop)]
            err = abs(mine - ref) / max(abs(ref), 1e-12)
            if err > worst[0] or worst[1] is None:
                worst = (err, f"{spec['name']} {prop}: sinew {mine} OpenSim {ref}")
        if family == "millard2012":
            ref = mm.get_ActiveForceLengthCurve().get_minimum_value()
            mine = spec[family]["active_force_length"]["minimum_value"]
            if abs(mine - ref) > worst[0]:
                worst = (abs(mine - ref), f"{spec['name']} ActiveForceLengthCurve minimum_value")
    return worst


def check_schutte(spec, m, props):
    """A Schutte1993Muscle_Deprecated's constants and curves (by property name, as the class
    has no Python binding) against the imported ones: each constant, and each curve's OpenSim
    value at every imported knot against the knot's value (a passive curve the file leaves out
    is OpenSim's exponential in both)."""
    worst = (0.0, None)
    mine_all = spec["schutte1993"]
    for prop in props:
        ref = osim.PropertyHelper.getValueDouble(m.getPropertyByName(prop))
        err = abs(mine_all[prop] - ref) / max(abs(ref), 1e-12)
        if err > worst[0] or worst[1] is None:
            worst = (err, f"{spec['name']} {prop}: sinew {mine_all[prop]} OpenSim {ref}")
    for curve in ["tendon_force_length_curve", "active_force_length_curve", "passive_force_length_curve"]:
        knots = mine_all.get(curve)
        if knots is None:
            continue
        f = osim.Function.safeDownCast(m.getPropertyByName(curve).getValueAsObject())
        for x, y in zip(knots["x"], knots["y"]):
            # Normalised forces: relative to their scale 1 near zero (OpenSim leaves 1e-19 there).
            err = abs(f.calcValue(osim.Vector(1, float(x))) - y) / max(abs(y), 1.0)
            if err > worst[0]:
                worst = (err, f"{spec['name']} {curve} at knot {x}")
    return worst


def read_motion(path, names, osm):
    with open(path) as fh:
        lines = fh.read().splitlines()
    in_deg = False
    k = 0
    for k, line in enumerate(lines):
        if line.strip().lower().startswith("indegrees"):
            in_deg = line.split("=")[1].strip().lower() == "yes"
        if line.strip().lower() == "endheader":
            break
    header = lines[k + 1].split("\t")
    rows = [list(map(float, l.split())) for l in lines[k + 2:] if l.strip()]
    cols = []
    for n in names:
        keys = [i for i, h in enumerate(header) if h.strip() == n or h.strip().endswith("/" + n + "/value")]
        if not keys:
            raise SystemExit(f"motion {path}: no column for coordinate {n}")
        cols.append(keys[0])
    out = []
    for r in rows:
        q = []
        for n, c in zip(names, cols):
            x = r[c]
            if in_deg and osm.coords.get(n).getMotionType() == 1:  # Rotational
                x = math.radians(x)
            q.append(x)
        out.append(q)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("problem")
    ap.add_argument("--states", type=int, default=50)
    ap.add_argument("--motion")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fd-states", type=int, default=10)
    ap.add_argument("--sinew", default=DEFAULT_SINEW)
    ap.add_argument("--skip-wrapped", action="store_true",
                    help="keep muscle evaluations where OpenSim has a wrap active out of the pass/fail "
                         "decision; they are still measured and printed (not gated)")
    ap.add_argument("--length-tol", type=float,
                    help="tolerance of every muscle length (m), with or without a wrap (default 1e-6, 2e-5 wrapped)")
    ap.add_argument("--arm-tol", type=float,
                    help="tolerance of every moment arm (m) (default 1e-5, 1e-4 over an ellipsoid)")
    a = ap.parse_args()

    prob = json.load(open(a.problem))
    osm = OsimModel(a.model)
    coords = [c for c in prob.get("coordinates", []) if "coupled" not in c]
    names = [c["name"] for c in coords]
    rng = np.random.default_rng(a.seed)
    states = []
    for _ in range(a.states):
        q = []
        for c in coords:
            lo, hi = c.get("range", [-1.0, 1.0])
            q.append(rng.uniform(lo, hi))
        qd = rng.uniform(-2.0, 2.0, len(names))
        states.append(("random", np.array(q), qd))
    if a.motion:
        for q in read_motion(a.motion, names, osm):
            states.append(("motion", np.array(q), rng.uniform(-1.0, 1.0, len(names))))

    worst = {k: (0.0, None) for k in ["mass_matrix", "coriolis", "coriolis_opensim_id", "coriolis_vs_opensim_M",
                                        "opensim_c_vs_its_M", "gravity", "length_nowrap", "length_wrap",
                                        "moment_arms_nowrap", "moment_arms_wrap", "moment_arms_ellipsoid",
                                        "fd_arms", "fd_arms_wrap", "family_params", "osim_fd_arms_vs_sinew",
                                        "osim_arms_vs_osim_fd"]}
    tol = {"mass_matrix": 1e-9, "coriolis": 1e-9, "coriolis_opensim_id": None, "coriolis_vs_opensim_M": 1e-7,
           "opensim_c_vs_its_M": None, "gravity": 1e-9, "length_nowrap": 1e-6, "length_wrap": 2e-5,
           "moment_arms_nowrap": 1e-5, "moment_arms_wrap": 1e-5, "moment_arms_ellipsoid": 1e-4, "fd_arms": 1e-6,
           # Over a wrap sinew's moment arms are OpenSim's force model, -dL/dq only on a geodesic.
           "fd_arms_wrap": None, "family_params": 1e-12, "osim_fd_arms_vs_sinew": None, "osim_arms_vs_osim_fd": None}
    if a.length_tol is not None:
        tol["length_nowrap"] = tol["length_wrap"] = a.length_tol
    if a.arm_tol is not None:
        tol["moment_arms_nowrap"] = tol["moment_arms_wrap"] = tol["moment_arms_ellipsoid"] = a.arm_tol
    wrapped_keys = {"length_wrap", "moment_arms_wrap", "moment_arms_ellipsoid", "fd_arms_wrap"}
    # (muscle, wraps) -> [n, worst length, worst arm, worst arm vs OpenSim -dL/dq,
    #                     worst OpenSim computeMomentArm vs OpenSim -dL/dq]
    per_wrap = {}
    counts = {"wrapped": 0, "ellipsoid": 0, "total": 0, "coriolis_from_M": 0}

    def upd(key, err, where):
        if err > worst[key][0]:
            worst[key] = (err, where)

    worst["family_params"] = check_families(prob, osm)
    for k, (kind, q, qd) in enumerate(states):
        sj = sinew_inspect(a.sinew, a.problem, q, qd)
        if sj["coordinates"] != names:
            raise SystemExit(f"coordinate order differs: sinew {sj['coordinates']} vs problem {names}")
        M, c, g = osm.dynamics(names, q, qd)
        where = f"{kind} state {k} q={np.round(q, 4).tolist()}"
        for key, ref in [("mass_matrix", M), ("coriolis", c), ("gravity", g)]:
            mine = np.asarray(sj[key], float)
            scale = max(np.abs(ref).max(), 1e-12)
            err = np.abs(mine - ref).max() / scale
            if key == "coriolis":
                upd("coriolis_opensim_id", err, where)
                if err > tol["coriolis"]:
                    # Is OpenSim's inverse dynamics consistent with its own M here? Where it
                    # is not (three rotations driven by one coordinate), the Coriolis term of
                    # OpenSim's M is the reference.
                    cm = coriolis_from_mass_matrix(osm, names, q, qd)
                    e_mine = np.abs(mine - cm).max() / scale
                    e_osim = np.abs(c - cm).max() / scale
                    upd("coriolis_vs_opensim_M", e_mine, where)
                    upd("opensim_c_vs_its_M", e_osim, where)
                    if e_osim > 100 * e_mine:
                        counts["coriolis_from_M"] += 1
                        continue
            upd(key, err, where)
        ms = osm.muscles_at(names, q)
        for mu, sm in zip(ms, sj["muscles"]):
            assert mu["name"] == sm["name"]
            counts["total"] += 1
            counts["wrapped"] += mu["wrapped"]
            counts["ellipsoid"] += mu["ellipsoid"]
            el = abs(sm["length"] - mu["length"])
            upd("length_wrap" if mu["wrapped"] else "length_nowrap", el, f"{where} {mu['name']}")
            ea = np.abs(np.asarray(sm["moment_arms"]) - mu["arms"]).max()
            key = "moment_arms_ellipsoid" if mu["ellipsoid"] else ("moment_arms_wrap" if mu["wrapped"] else "moment_arms_nowrap")
            upd(key, ea, f"{where} {mu['name']}")
            if mu["wrapped"]:
                i_m = [m["name"] for m in ms].index(mu["name"])
                e_fd = e_os = 0.0
                if k < a.fd_states:
                    fd = np.zeros(len(names))
                    for j in range(len(names)):
                        h = 1e-6
                        qp, qm = q.copy(), q.copy()
                        qp[j] += h
                        qm[j] -= h
                        fd[j] = -(osm.lengths_at(names, qp, [i_m])[0] - osm.lengths_at(names, qm, [i_m])[0]) / (2 * h)
                    e_fd = np.abs(np.asarray(sm["moment_arms"]) - fd).max()
                    upd("osim_fd_arms_vs_sinew", e_fd, f"{where} {mu['name']}")
                    e_os = np.abs(mu["arms"] - fd).max()
                    upd("osim_arms_vs_osim_fd", e_os, f"{where} {mu['name']}")
                pw = per_wrap.setdefault((mu["name"], mu["wraps"]), [0, 0.0, 0.0, 0.0, 0.0])
                pw[0] += 1
                pw[1], pw[2], pw[3], pw[4] = max(pw[1], el), max(pw[2], ea), max(pw[3], e_fd), max(pw[4], e_os)
        if k < a.fd_states:
            h = 1e-6
            for j in range(len(names)):
                qp, qm = q.copy(), q.copy()
                qp[j] += h
                qm[j] -= h
                lp = sinew_inspect(a.sinew, a.problem, qp, qd)["muscles"]
                lm = sinew_inspect(a.sinew, a.problem, qm, qd)["muscles"]
                for i, sm in enumerate(sj["muscles"]):
                    fd = -(lp[i]["length"] - lm[i]["length"]) / (2 * h)
                    upd("fd_arms_wrap" if ms[i]["wrapped"] else "fd_arms", abs(fd - sm["moment_arms"][j]),
                        f"{where} {sm['name']} d/d{names[j]}")

    print(f"{a.model}: {len(states)} states, {counts['total']} muscle evaluations "
          f"({counts['wrapped']} with a wrap active, {counts['ellipsoid']} on an ellipsoid"
          f"{', not gated (--skip-wrapped)' if a.skip_wrapped else ''})")
    if counts["coriolis_from_M"]:
        print(f"  at {counts['coriolis_from_M']} states OpenSim's inverse dynamics disagrees with its own M: there "
              "sinew's c is checked against the Coriolis term of OpenSim's M (coriolis_vs_opensim_M)")
    bad = False
    for key, (err, where) in worst.items():
        if tol[key] is None:
            print(f"  {key:<22} worst {err:.3e} (reported)  at {where}")
            continue
        gated = not (a.skip_wrapped and key in wrapped_keys)
        flag = ("ok" if err <= tol[key] else "FAIL") if gated else "not gated"
        bad |= gated and err > tol[key]
        print(f"  {key:<22} worst {err:.3e} (tol {tol[key]:.0e}) {flag}  at {where}")
    if per_wrap:
        print("  with a wrap active, per muscle and active wrap objects (m):")
        print(f"    {'muscle':<10} {'wraps':<28} {'n':>4} {'length':>10} {'arms':>10} {'arms vs OpenSim -dL/dq':>24}"
              f" {'OpenSim arms vs its -dL/dq':>28}")
        for (mname, wr), (n, el, ea, ef, eo) in sorted(per_wrap.items()):
            print(f"    {mname:<10} {wr:<28} {n:>4} {el:>10.2e} {ea:>10.2e} {ef:>24.2e} {eo:>28.2e}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
