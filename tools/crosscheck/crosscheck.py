#!/usr/bin/env python3
"""Cross-check `sinew inspect --json` against Pinocchio, an independent rigid-body library.

For a sinew problem file this script builds the equivalent Pinocchio model, draws random
states (q, qd), asks the sinew binary for its model quantities at each state and compares:

  mass_matrix       M(q)            Pinocchio CRBA (upper triangle, symmetrised)
  coriolis          c(q, qd)        rnea(q, qd, 0) - g(q)
  gravity           g(q)            computeGeneralizedGravity(q)
  kinetic_energy    T(q, qd)        computeKineticEnergy
  potential_energy  V(q)            computePotentialEnergy (same zero: V = -sum m gravity.com)
  total_mass                        computeTotalMass
  length            L(q)            path points placed with Pinocchio frame placements
  moment_arms       R = -dL/dq      (a) from Pinocchio point Jacobians
                                    (b) central finite differences of the Pinocchio lengths
  length_rate       dL/dt           -R qd  (R from Pinocchio Jacobians)
  moment_arm_rates  dR/dt           central finite differences of the Pinocchio R along qd

Muscles with `constant_moment_arms` have no geometry in Pinocchio; they are checked
against their defining formula L = L0 - r.q, R = r, dL/dt = -r.qd, dR/dt = 0.

Error measure (norm-wise, per state, per quantity):
    err_k = ||a_k - b_k||_inf / max(||b_k||_inf, 1e-12)
where a is sinew, b the reference and the norm runs over every entry of that quantity at
state k (the whole n x n mass matrix, the whole muscles x joints moment-arm matrix, the
vector of all muscle lengths, ...). The reported figure is max_k err_k. The exit code is 1
if any reported figure exceeds --tol (default 1e-6), else 0.

Usage:
    pip install pin numpy
    python3 tools/crosscheck/crosscheck.py problems/shoulder.json --states 200
"""

import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
DEFAULT_SINEW = os.path.join(REPO, "target", "release", "sinew")
FLOOR = 1e-12


# --------------------------------------------------------------------------- model
class PinModel:
    """Pinocchio model of a sinew problem plus the muscle path-point frames."""

    def __init__(self, prob):
        self.prob = prob
        model = pin.Model()
        model.name = str(prob.get("name", "sinew"))
        model.gravity = pin.Motion(np.asarray(prob["gravity"], float), np.zeros(3))

        # Each sinew joint frame = (Pinocchio joint id, its Pinocchio frame id, placement of
        # the sinew frame in that Pinocchio joint's frame). Fixed sinew joints add no
        # Pinocchio joint: their frame is a constant placement in the parent's.
        self.jframe = {}
        self.body_placement = {}
        self.body_joint = {}
        prev = None
        bodies = {b["name"]: b for b in prob["bodies"]}

        def rot_xyz(o):
            o = o or [0.0, 0.0, 0.0]
            return pin.utils.rotate("x", o[0]) @ pin.utils.rotate("y", o[1]) @ pin.utils.rotate("z", o[2])

        def body_se3(b):
            return pin.SE3(rot_xyz(b.get("orientation")), np.asarray(b.get("origin", [0, 0, 0]), float))

        for j in prob["joints"]:
            own = pin.SE3(rot_xyz(j.get("orientation")), np.asarray(j["origin"], float))
            par = j.get("parent")
            if par is None:
                base = self.jframe[prev] if prev is not None else (0, 0, pin.SE3.Identity())
                placement = base[2] * own
            elif par == "ground":
                base = (0, 0, pin.SE3.Identity())
                placement = own
            else:
                b = bodies[par]
                base = self.jframe[b["joint"]]
                placement = base[2] * body_se3(b) * own
            kind = j.get("kind", "revolute")
            if kind == "fixed":
                self.jframe[j["name"]] = (base[0], base[1], placement)
            else:
                axis = np.asarray(j["axis"], float)
                axis = axis / np.linalg.norm(axis)
                jm = pin.JointModelRevoluteUnaligned(axis) if kind == "revolute" else pin.JointModelPrismaticUnaligned(axis)
                jid = model.addJoint(base[0], jm, placement, j["name"])
                fid = model.addJointFrame(jid, base[1])
                self.jframe[j["name"]] = (jid, fid, pin.SE3.Identity())
            prev = j["name"]

        for b in prob["bodies"]:
            jid, fid, jp = self.jframe[b["joint"]]
            placement = jp * body_se3(b)
            it = b.get("inertia", {})
            ixx, iyy, izz = it.get("ixx", 0.0), it.get("iyy", 0.0), it.get("izz", 0.0)
            ixy, ixz, iyz = it.get("ixy", 0.0), it.get("ixz", 0.0), it.get("iyz", 0.0)
            inertia_com = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], float)
            inertia = pin.Inertia(float(b["mass"]), np.asarray(b["com"], float), inertia_com)
            model.appendBodyToJoint(jid, inertia, placement)
            model.addBodyFrame(b["name"], jid, placement, fid)
            self.body_placement[b["name"]] = placement
            self.body_joint[b["name"]] = (jid, fid)

        # Muscles: one operational frame per path point on a body (ground points are fixed).
        self.muscles = []
        for m in prob.get("muscles", []):
            if "path" in m:
                pts = []
                for k, p in enumerate(m["path"]):
                    point = np.asarray(p["point"], float)
                    if p["body"] == "ground":
                        pts.append(("ground", point))
                    else:
                        jid, pf = self.body_joint[p["body"]]
                        # point in joint frame = body placement * point
                        in_joint = self.body_placement[p["body"]].act(point)
                        fr = pin.Frame(f"{m['name']}_p{k}", jid, pf,
                                       pin.SE3(np.eye(3), in_joint), pin.FrameType.OP_FRAME)
                        pts.append(("frame", model.addFrame(fr)))
                self.muscles.append((m["name"], "path", pts))
            elif "constant_moment_arms" in m:
                cm = m["constant_moment_arms"]
                self.muscles.append((m["name"], "const",
                                     (float(cm["length_at_zero"]),
                                      np.asarray(cm["moment_arms"], float))))
            else:
                raise ValueError(f"muscle {m.get('name')}: unknown geometry {sorted(m)}")

        self.model = model
        self.data = model.createData()
        self.nv = model.nv

    # ---- dynamics
    def dynamics(self, q, qd):
        model, data = self.model, self.data
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        nle = pin.rnea(model, data, q, qd, np.zeros(self.nv)).copy()
        ke = pin.computeKineticEnergy(model, data, q, qd)
        pe = pin.computePotentialEnergy(model, data, q)
        return {"mass_matrix": M, "coriolis": nle - g, "gravity": g,
                "kinetic_energy": np.array([ke]), "potential_energy": np.array([pe]),
                "total_mass": np.array([pin.computeTotalMass(model)])}

    # ---- muscle geometry
    def lengths(self, q):
        """Muscle lengths only (used for finite differences)."""
        return self.lengths_and_arms(q, jac=False)[0]

    def lengths_and_arms(self, q, jac=True):
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        if jac:
            pin.computeJointJacobians(model, data, q)
        nm = len(self.muscles)
        L = np.zeros(nm)
        R = np.zeros((nm, self.nv))
        for i, (_, kind, spec) in enumerate(self.muscles):
            if kind == "const":
                L0, r = spec
                L[i] = L0 - r @ q
                R[i] = r
                continue
            pos, J = [], []
            for where, val in spec:
                if where == "ground":
                    pos.append(val)
                    J.append(np.zeros((3, self.nv)))
                else:
                    pos.append(data.oMf[val].translation.copy())
                    if jac:
                        Jf = pin.getFrameJacobian(model, data, val, pin.LOCAL_WORLD_ALIGNED)
                        J.append(Jf[:3].copy())
            dLdq = np.zeros(self.nv)
            for a in range(len(pos) - 1):
                d = pos[a + 1] - pos[a]
                ln = np.linalg.norm(d)
                L[i] += ln
                if jac:
                    dLdq += (d / ln) @ (J[a + 1] - J[a])
            R[i] = -dLdq
        return L, R

    def const_mask(self):
        return np.array([kind == "const" for _, kind, _ in self.muscles])


# --------------------------------------------------------------------------- sinew
def fmt(v):
    return ",".join(repr(float(x)) for x in v)


def run_sinew(sinew, problem, q, qd):
    cmd = [sinew, "inspect", problem, f"--q={fmt(q)}", f"--qd={fmt(qd)}", "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


# --------------------------------------------------------------------------- compare
def rel_err(a, b):
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"shape mismatch {a.shape} vs {b.shape}")
    diff = np.max(np.abs(a - b)) if a.size else 0.0
    scale = np.max(np.abs(b)) if b.size else 0.0
    return diff / max(scale, FLOOR), diff


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("problem")
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--q-range", type=float, default=None,
                    help="q ~ U[-a, a] per joint (default pi; 1.5 for the shoulder problem)")
    ap.add_argument("--qd-range", type=float, default=3.0, help="qd ~ U[-a, a] (default 3)")
    ap.add_argument("--sinew", default=DEFAULT_SINEW)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--fd-step", type=float, default=1e-5,
                    help="central-difference step for the finite-difference checks")
    ap.add_argument("--json-out", default=None, help="write the summary as JSON here")
    args = ap.parse_args()

    with open(args.problem) as f:
        prob = json.load(f)
    name = str(prob.get("name", os.path.basename(args.problem)))
    q_range = args.q_range if args.q_range is not None else (1.5 if name == "shoulder" else math.pi)

    pm = PinModel(prob)
    n = pm.nv
    names = [m[0] for m in pm.muscles]
    rng = np.random.default_rng(args.seed)
    h = args.fd_step

    # quantity -> list of (err, abs diff, state index, sinew value, reference value)
    rows = {}

    def record(key, a, b, k):
        e, d = rel_err(a, b)
        cur = rows.setdefault(key, {"max_rel": 0.0, "max_abs": 0.0, "worst": None, "n": 0})
        cur["n"] += 1
        cur["max_abs"] = max(cur["max_abs"], d)
        if cur["worst"] is None or e > cur["max_rel"]:
            cur["max_rel"] = e
            cur["worst"] = {"state": k, "sinew": np.asarray(a, float).tolist(),
                            "reference": np.asarray(b, float).tolist()}

    states = []
    for k in range(args.states):
        q = rng.uniform(-q_range, q_range, n)
        qd = rng.uniform(-args.qd_range, args.qd_range, n)
        states.append((q.tolist(), qd.tolist()))
        s = run_sinew(args.sinew, args.problem, q, qd)

        ref = pm.dynamics(q, qd)
        record("mass_matrix", s["mass_matrix"], ref["mass_matrix"], k)
        record("coriolis", s["coriolis"], ref["coriolis"], k)
        record("gravity", s["gravity"], ref["gravity"], k)
        record("total_mass", [s["total_mass"]], ref["total_mass"], k)
        if "kinetic_energy" in s:
            record("kinetic_energy", [s["kinetic_energy"]], ref["kinetic_energy"], k)
        if "potential_energy" in s:
            record("potential_energy", [s["potential_energy"]], ref["potential_energy"], k)

        if not names:
            continue
        sm = {m["name"]: m for m in s["muscles"]}
        if sorted(sm) != sorted(names):
            raise SystemExit(f"muscle names differ: sinew {sorted(sm)} vs file {sorted(names)}")
        sL = np.array([sm[nm]["length"] for nm in names])
        sR = np.array([sm[nm]["moment_arms"] for nm in names])
        sLd = np.array([sm[nm]["length_rate"] for nm in names])
        sRd = np.array([sm[nm]["moment_arm_rates"] for nm in names])

        L, R = pm.lengths_and_arms(q)
        # third method: central differences of the Pinocchio lengths
        R_fd = np.zeros_like(R)
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            R_fd[:, j] = -(pm.lengths(q + e) - pm.lengths(q - e)) / (2 * h)
        # moment-arm rates: central differences of the Jacobian moment arms along qd
        _, Rp = pm.lengths_and_arms(q + h * qd)
        _, Rm = pm.lengths_and_arms(q - h * qd)
        Rd = (Rp - Rm) / (2 * h)
        cm = pm.const_mask()
        Rd[cm] = 0.0  # exact for constant moment arms

        record("length", sL, L, k)
        record("moment_arms (vs Pinocchio Jacobians)", sR, R, k)
        record("moment_arms (vs FD of Pinocchio lengths)", sR, R_fd, k)
        record("[ref] Pinocchio Jacobian vs FD moment arms", R, R_fd, k)
        record("length_rate (vs -R qd)", sLd, -R @ qd, k)
        record("moment_arm_rates (vs FD of R along qd)", sRd, Rd, k)

    # ---- report
    width = max(len(k) for k in rows)
    print(f"problem {args.problem} ({name}): {n} DOF, {len(names)} muscles, "
          f"{args.states} states, seed {args.seed}, q ~ U[-{q_range:g}, {q_range:g}], "
          f"qd ~ U[-{args.qd_range:g}, {args.qd_range:g}]")
    print("error = max over states of ||sinew - ref||_inf / max(||ref||_inf, 1e-12)")
    print(f"{'quantity':<{width}}  {'max rel err':>12}  {'max abs err':>12}  worst state")
    failed = []
    for key, r in rows.items():
        flag = ""
        if r["max_rel"] > args.tol:
            flag = "  FAIL"
            failed.append(key)
        print(f"{key:<{width}}  {r['max_rel']:12.3e}  {r['max_abs']:12.3e}  "
              f"{r['worst']['state']}{flag}")
    for key in failed:
        w = rows[key]["worst"]
        q, qd = states[w["state"]]
        print(f"\nFAIL {key} at state {w['state']}: q={q} qd={qd}")
        print(f"  sinew:     {w['sinew']}")
        print(f"  reference: {w['reference']}")

    if args.json_out:
        with open(args.json_out, "w") as f:
            json.dump({"problem": args.problem, "states": args.states, "seed": args.seed,
                       "q_range": q_range, "qd_range": args.qd_range, "tol": args.tol,
                       "results": rows,
                       "worst_states": {k: states[r["worst"]["state"]] for k, r in rows.items()}},
                      f, indent=1)
    print("\nRESULT:", "FAIL " + ", ".join(failed) if failed else f"all within {args.tol:g}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
