#!/usr/bin/env python3
"""Cross-check sinew's muscle curve families against OpenSim 4.6's own classes.

Every curve of every family (values, slopes and inverses) is evaluated at >= 200 points with
OpenSim's classes and with sinew (`cargo run --release --example curves_dump`), for OpenSim's
default parameters and for non-default sets (the MoBL-ARMS Millard curves of
/work/shared/data/mobl_arms_muscles.json, Thelen with FmaxTendonStrain 0.033, ...).

* Thelen 2003: OpenSim does not expose `Thelen2003Muscle`'s curve functions, so a one-muscle
  model (ground -> slider -> body) is put in chosen states and the muscle's reported
  multipliers, tendon force and stiffness, fibre stiffness and normalised fibre velocity are
  read back (fibre stiffness at two tendon forces separates the active and passive slopes).
* DeGroote-Fregly 2016: `DeGrooteFregly2016Muscle.calc*` methods.
* Millard 2012: `ActiveForceLengthCurve`, `ForceVelocityCurve`, `ForceVelocityInverseCurve`,
  `FiberForceLengthCurve`, `TendonForceLengthCurve` (`calcValue` / `calcDerivative`).
* Pennation (constant fibre thickness): `Thelen2003Muscle.getCosPennationAngle`.
* The muscle contract (`HillMuscle`, pennated): OpenSim's `Thelen2003Muscle` and
  `Millard2012EquilibriumMuscle` (fibre damping 0.1) solve the fibre velocity at chosen states;
  sinew's `rate_at_activation` / `activation` must reproduce it.

Where OpenSim offers no inverse (tendon strain from force, Millard's force-velocity inverse
with zero end slopes) the inverse is checked as a round trip through OpenSim's forward curve.
Where OpenSim offers no slope (DeGroote's force-velocity) it is compared with a Richardson
(4th-order) central difference of OpenSim's curve.

Error metric per point: |sinew - OpenSim| / max(|OpenSim|, 1e-6). Tolerances: closed-form
families 1e-9, Millard's Bezier curves 1e-6. Prints a table of the worst error per curve and
exits 1 if any exceeds its tolerance.

Usage: python3 tools/crosscheck/opensim_curves.py [--points N]
"""

import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np
import opensim as osim

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
MOBL = "/work/shared/data/mobl_arms_muscles.json"
TOL_CLOSED = 1e-9
TOL_BEZIER = 1e-6
FLOOR = 1e-6


class Checks:
    """Collects (label, tol, sinew request, OpenSim reference) and compares them in one run."""

    def __init__(self):
        self.items = []

    def add(self, label, tol, family, params, curve, x, ref, activation=None):
        x = [float(v) for v in x]
        ref = [float(v) for v in ref]
        assert len(x) == len(ref)
        ev = {"curve": curve, "x": x}
        if activation is not None:
            ev["activation"] = [float(a) for a in activation]
        self.items.append((label, tol, {"family": family, "params": params, "eval": [ev]}, ref))

    def run(self):
        jobs = [job for (_, _, job, _) in self.items]
        out = subprocess.run(
            ["cargo", "run", "--release", "--quiet", "--example", "curves_dump"],
            cwd=ROOT, input=json.dumps(jobs), capture_output=True, text=True)
        if out.returncode != 0:
            sys.stderr.write(out.stderr)
            sys.exit("curves_dump failed")
        results = json.loads(out.stdout)
        rows, failed = [], False
        for (label, tol, _, ref), res in zip(self.items, results):
            got = np.array([np.nan if v is None else v for v in res[0]], dtype=float)
            ref = np.array(ref, dtype=float)
            err = np.abs(got - ref) / np.maximum(np.abs(ref), FLOOR)
            err[~np.isfinite(err)] = np.inf
            worst = int(np.argmax(err))
            ok = err[worst] <= tol
            failed |= not ok
            rows.append((label, len(ref), float(err[worst]), float(ref[worst]), float(got[worst]), tol, ok))
        width = max(len(r[0]) for r in rows)
        print(f"{'curve':<{width}}  {'n':>4}  {'worst rel err':>13}  {'tol':>7}  at OpenSim value")
        for label, n, e, r, g, tol, ok in rows:
            flag = "" if ok else f"   FAIL (sinew {g!r})"
            print(f"{label:<{width}}  {n:>4}  {e:>13.3e}  {tol:>7.0e}  {r!r}{flag}")
        return not failed


def rich_diff(f, x, h):
    """Richardson-extrapolated central difference (error O(h^4))."""
    d1 = (f(x + h) - f(x - h)) / (2 * h)
    d2 = (f(x + 2 * h) - f(x - 2 * h)) / (4 * h)
    return (4 * d1 - d2) / 3


# ----------------------------------------------------------------------------- Thelen 2003
THELEN_PROPS = {
    "fmax_tendon_strain": "FmaxTendonStrain", "fmax_muscle_strain": "FmaxMuscleStrain",
    "kshape_active": "KshapeActive", "kshape_passive": "KshapePassive", "af": "Af", "flen": "Flen",
    "fv_linear_extrap_threshold": "fv_linear_extrap_threshold",
    "minimum_activation": "minimum_activation",
}


class ThelenRig:
    """One muscle (Thelen2003Muscle by default) between ground and a body on a slider: path
    length = coordinate."""

    def __init__(self, params, f_max=1000.0, l_opt=0.1, l_slack=0.2, alpha=0.0, cls=None):
        cls = cls or osim.Thelen2003Muscle
        self.model = osim.Model()
        body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
        self.model.addBody(body)
        joint = osim.SliderJoint("s", self.model.getGround(), body)
        self.model.addJoint(joint)
        m = cls("m", f_max, l_opt, l_slack, alpha)
        m.addNewPathPoint("p0", self.model.getGround(), osim.Vec3(0))
        m.addNewPathPoint("p1", body, osim.Vec3(0))
        for key, value in params.items():
            getattr(m, "set_" + THELEN_PROPS[key])(value)
        # OpenSim requires min_control >= minimum_activation.
        m.setMinControl(max(m.getMinControl(), m.get_minimum_activation()))
        self.model.addForce(m)
        self.state = self.model.initSystem()
        self.muscle = cls.safeDownCast(self.model.getForceSet().get("m"))
        self.coord = self.model.getCoordinateSet().get(0)
        self.f_max, self.l_opt, self.l_slack, self.alpha = f_max, l_opt, l_slack, alpha

    def at(self, fiber_length, mt_length, activation):
        s, m = self.state, self.muscle
        self.coord.setValue(s, mt_length)
        m.setActivation(s, activation)
        m.setFiberLength(s, fiber_length)
        self.model.realizeDynamics(s)
        return {
            "l": m.getNormalizedFiberLength(s), "strain": m.getTendonStrain(s),
            "ft": m.getTendonForce(s) / self.f_max,
            "kt": m.getTendonStiffness(s) * self.l_slack / self.f_max,
            "kf": m.getFiberStiffness(s) * self.l_opt / self.f_max,
            "fal": m.getActiveForceLengthMultiplier(s), "fpe": m.getPassiveForceMultiplier(s),
            "fv": m.getForceVelocityMultiplier(s), "v": m.getNormalizedFiberVelocity(s),
            "cos": m.getCosPennationAngle(s), "x": m.getFiberLengthAlongTendon(s),
            "phi": m.getTendonForce(s), "vm": m.getFiberVelocity(s), "a": m.getActivation(s),
        }


def thelen_checks(checks, name, params, n):
    fam, tol = "thelen2003", TOL_CLOSED
    rig = ThelenRig(params)
    lo, ls = rig.l_opt, rig.l_slack
    e0 = params.get("fmax_tendon_strain", 0.04)

    # Tendon: fibre at L_opt, no pennation; strains across slack, toe and linear regions.
    strains = np.linspace(-0.2 * e0, 2.0 * e0, n)
    st = [rig.at(lo, ls * (1 + e) + lo, 1.0) for e in strains]
    x = [r["strain"] for r in st]
    checks.add(f"thelen2003[{name}].tendon_force", tol, fam, params, "tendon_force", x, [r["ft"] for r in st])
    checks.add(f"thelen2003[{name}].tendon_force_slope", tol, fam, params, "tendon_force_slope", x,
               [r["kt"] for r in st])
    pos = [r for r in st if r["strain"] > 1e-4 * e0]
    checks.add(f"thelen2003[{name}].tendon_strain (inverse, round trip)", tol, fam, params, "tendon_strain",
               [r["ft"] for r in pos], [r["strain"] for r in pos])

    # Fibre force-length: two tendon forces per fibre length separate df_L and df_PE in the
    # fibre stiffness k = (a f_V) f_L' + f_PE'  (normalised), with a f_V = (f_T - f_PE)/f_L.
    lengths = np.linspace(0.4, 1.8, n)
    al, pl, dal, dpl, xl = [], [], [], [], []
    for l in lengths:
        r1 = rig.at(l * lo, ls * (1 + 0.3 * e0) + l * lo, 1.0)
        r2 = rig.at(l * lo, ls * (1 + 1.2 * e0) + l * lo, 1.0)
        p1 = (r1["ft"] - r1["fpe"]) / r1["fal"]
        p2 = (r2["ft"] - r2["fpe"]) / r2["fal"]
        d_active = (r1["kf"] - r2["kf"]) / (p1 - p2)
        xl.append(r1["l"])
        al.append(r1["fal"])
        pl.append(r1["fpe"])
        dal.append(d_active)
        dpl.append(r1["kf"] - p1 * d_active)
    checks.add(f"thelen2003[{name}].active_force_length", tol, fam, params, "active_force_length", xl, al)
    checks.add(f"thelen2003[{name}].active_force_length_slope", tol, fam, params, "active_force_length_slope",
               xl, dal)
    checks.add(f"thelen2003[{name}].passive_force_length", tol, fam, params, "passive_force_length", xl, pl)
    # The passive slope comes from a difference of stiffnesses: absolute accuracy ~1e-13.
    checks.add(f"thelen2003[{name}].passive_force_length_slope", tol, fam, params,
               "passive_force_length_slope", xl, dpl)

    # Force-velocity: choose f_V (through the tendon force) at several activations; OpenSim
    # returns the normalised fibre velocity (calcdlceN) and the multiplier it used.
    flen = params.get("flen", 1.4)
    a_min = params.get("minimum_activation", 0.01)
    fvs, vs, acts = [], [], []
    per = max(n // 4, 50)
    for a in (a_min, 0.2, 0.6, 1.0):
        for fv in np.linspace(-0.3, 1.1 * flen, per):
            # At l = 1.3 the passive force lets the active demand go negative.
            l = 1.0 if fv > 0.05 else 1.3
            fal = math.exp(-(l - 1) ** 2 / params.get("kshape_active", 0.45))
            k, e0m = params.get("kshape_passive", 5.0), params.get("fmax_muscle_strain", 0.6)
            fpe = (math.exp(k * (l - 1) / e0m) - 1) / (math.exp(k) - 1) if l > 1 else 0.0
            ft = a * fal * fv + fpe
            if ft <= 1e-6:
                continue
            strain = thelen_strain(params, ft)
            r = rig.at(l * lo, ls * (1 + strain) + l * lo, a)
            fvs.append(r["fv"])
            vs.append(r["v"])
            acts.append(a)
    checks.add(f"thelen2003[{name}].force_velocity_inverse_at (calcdlceN)", tol, fam, params,
               "force_velocity_inverse_at", fvs, vs, acts)
    checks.add(f"thelen2003[{name}].force_velocity_at (inverse of calcdlceN)", tol, fam, params,
               "force_velocity_at", vs, fvs, acts)


def thelen_strain(params, ft):
    """Thelen's closed-form tendon inverse, only to place states (the checks use OpenSim's)."""
    e0 = params.get("fmax_tendon_strain", 0.04)
    e3 = math.exp(3.0)
    etoe = 99 * e0 * e3 / (166 * e3 - 67)
    klin = 0.67 / (e0 - etoe)
    if ft > 0.33:
        return etoe + (ft - 0.33) / klin
    return etoe / 3.0 * math.log1p(ft * (e3 - 1) / 0.33)


def pennation_checks(checks, n):
    rig = ThelenRig({}, alpha=0.4)
    lo = rig.l_opt
    h = lo * math.sin(0.4)
    xs, cs = [], []
    for l_m in np.linspace(1.05 * h, 2.0 * lo, n):
        r = rig.at(l_m, rig.l_slack + l_m, 1.0)
        xs.append(r["l"] * lo)
        cs.append(r["cos"])
    checks.add("pennation.cos_alpha (MuscleFixedWidthPennationModel)", TOL_CLOSED, "pennation",
               {"l_opt": lo, "alpha_opt": 0.4}, "cos_alpha", xs, cs)


def contract_checks(checks, n):
    """The muscle contract (HillMuscle) of sinew against OpenSim's equilibrium muscles with
    pennation: at states (fibre length, tendon strain, activation) OpenSim solves the fibre
    velocity; sinew's rate_at_activation(Φ, x, a) must give the same shortening rate
    u = -v_M / cos α, and activation(Φ, x, u) the same activation."""
    cases = [("thelen2003", osim.Thelen2003Muscle, {}, TOL_CLOSED, 0.4, 0.04),
             ("millard2012", osim.Millard2012EquilibriumMuscle, {}, TOL_BEZIER, 0.3, 0.049)]
    for model, cls, curves, tol, alpha, e0 in cases:
        rig = ThelenRig({}, alpha=alpha, cls=cls)
        lo, ls = rig.l_opt, rig.l_slack
        h = lo * math.sin(alpha)
        phis, xs, acts, us, coss = [], [], [], [], []
        per = max(n // 12, 17)
        for a in (0.2, 0.6, 1.0):
            for l in np.linspace(0.7, 1.3, 4):
                for e in np.linspace(0.2 * e0, 1.2 * e0, per):
                    l_m = l * lo
                    r = rig.at(l_m, ls * (1 + e) + math.sqrt(l_m * l_m - h * h), a)
                    # Physical states only: a positive force-velocity multiplier. (Where
                    # Thelen's linear concentric extension makes it negative, the active force
                    # is negative and several activations fit the same force and velocity.)
                    if not (abs(r["vm"]) < 0.9 * 10 * lo and r["phi"] > 0 and r["fv"] > 0):
                        continue
                    phis.append(r["phi"])
                    xs.append(r["x"])
                    acts.append(r["a"])
                    us.append(-r["vm"] / r["cos"])
                    coss.append(r["cos"])
        params = {"model": model, "curves": curves, "f_max": rig.f_max, "l_opt": lo, "l_slack": ls,
                  "v_max": 10 * lo, "pennation_rad": alpha}
        lab = f"contract[{model}, alpha {alpha}]"
        for curve, x, ref, extra in [
                ("rate_at_activation", phis, us, {"y": xs, "activation": acts}),
                ("activation", phis, acts, {"y": xs, "z": us}),
                ("cos_pennation", phis, coss, {"y": xs})]:
            checks.add(f"{lab}.{curve} (OpenSim fibre equilibrium)", tol, "muscle", params, curve, x, ref)
            checks.items[-1][2]["eval"][0].update({k: [float(v) for v in vals] for k, vals in extra.items()})


# ------------------------------------------------------------------------- DeGroote 2016
DEGROOTE_PROPS = {
    "tendon_strain_at_one_norm_force": "tendon_strain_at_one_norm_force",
    "passive_fiber_strain_at_one_norm_force": "passive_fiber_strain_at_one_norm_force",
    "active_force_width_scale": "active_force_width_scale",
}


def degroote_checks(checks, name, params, n):
    fam, tol = "degroote2016", TOL_CLOSED
    m = osim.DeGrooteFregly2016Muscle()
    for key, value in params.items():
        getattr(m, "set_" + DEGROOTE_PROPS[key])(value)
    m.finalizeFromProperties()
    e0 = params.get("tendon_strain_at_one_norm_force", 0.049)

    strains = np.linspace(-0.5 * e0, 2.0 * e0, n)
    checks.add(f"degroote2016[{name}].tendon_force", tol, fam, params, "tendon_force", strains,
               [m.calcTendonForceMultiplier(1 + e) for e in strains])
    checks.add(f"degroote2016[{name}].tendon_force_slope", tol, fam, params, "tendon_force_slope", strains,
               [m.calcTendonForceMultiplierDerivative(1 + e) for e in strains])
    forces = np.linspace(-0.15, 3.0, n)
    checks.add(f"degroote2016[{name}].tendon_strain (calcTendonForceLengthInverseCurve)", tol, fam, params,
               "tendon_strain", forces, [m.calcTendonForceLengthInverseCurve(f) - 1 for f in forces])

    lengths = np.linspace(0.2, 1.8, n)
    checks.add(f"degroote2016[{name}].active_force_length", tol, fam, params, "active_force_length", lengths,
               [m.calcActiveForceLengthMultiplier(l) for l in lengths])
    checks.add(f"degroote2016[{name}].active_force_length_slope", tol, fam, params,
               "active_force_length_slope", lengths,
               [m.calcActiveForceLengthMultiplierDerivative(l) for l in lengths])
    checks.add(f"degroote2016[{name}].passive_force_length", tol, fam, params, "passive_force_length",
               lengths, [m.calcPassiveForceMultiplier(l) for l in lengths])
    checks.add(f"degroote2016[{name}].passive_force_length_slope", tol, fam, params,
               "passive_force_length_slope", lengths, [m.calcPassiveForceMultiplierDerivative(l) for l in lengths])

    fv = osim.DeGrooteFregly2016Muscle.calcForceVelocityMultiplier
    fv_inv = osim.DeGrooteFregly2016Muscle.calcForceVelocityInverseCurve
    vs = np.linspace(-1.0, 1.0, n)
    checks.add(f"degroote2016[{name}].force_velocity", tol, fam, params, "force_velocity", vs, [fv(v) for v in vs])
    checks.add(f"degroote2016[{name}].force_velocity_slope (Richardson diff. of OpenSim)", tol, fam, params,
               "force_velocity_slope", vs, [rich_diff(fv, v, 3e-4) for v in vs])
    mults = np.linspace(0.0, 1.79, n)
    checks.add(f"degroote2016[{name}].force_velocity_inverse", tol, fam, params, "force_velocity_inverse",
               mults, [fv_inv(f) for f in mults])


# -------------------------------------------------------------------------- Millard 2012
def millard_curves(p):
    """OpenSim's four curve objects for a sinew Millard2012Params-shaped dict."""
    a = p.get("active_force_length", {})
    afl = osim.ActiveForceLengthCurve(
        a.get("min_norm_active_fiber_length", 0.47 - 0.0259), a.get("transition_norm_fiber_length", 0.73),
        a.get("max_norm_active_fiber_length", 1.8123), a.get("shallow_ascending_slope", 0.8616),
        a.get("minimum_value", 0.1))
    v = fv_args(p.get("force_velocity", {}))
    fvc = osim.ForceVelocityCurve(*v)
    f = p.get("fiber_force_length", {})
    ffl = osim.FiberForceLengthCurve()
    ffl.setCurveStrains(f.get("strain_at_zero_force", 0.0), f.get("strain_at_one_norm_force", 0.7))
    if "curviness" in f:
        ffl.setOptionalProperties(f["stiffness_at_low_force"], f["stiffness_at_one_norm_force"], f["curviness"])
    t = p.get("tendon_force_length", {})
    tfl = osim.TendonForceLengthCurve()
    tfl.setStrainAtOneNormForce(t.get("strain_at_one_norm_force", 0.049))
    if "curviness" in t:
        tfl.setOptionalProperties(t["stiffness_at_one_norm_force"], t["norm_force_at_toe_end"], t["curviness"])
    return afl, fvc, ffl, tfl


def fv_args(v):
    return (v.get("concentric_slope_at_vmax", 0.0), v.get("concentric_slope_near_vmax", 0.25),
            v.get("isometric_slope", 5.0), v.get("eccentric_slope_at_vmax", 0.0),
            v.get("eccentric_slope_near_vmax", 0.15), v.get("max_eccentric_velocity_force_multiplier", 1.4),
            v.get("concentric_curviness", 0.6), v.get("eccentric_curviness", 0.9))


def millard_checks(checks, name, params, n):
    fam, tol = "millard2012", TOL_BEZIER
    afl, fvc, ffl, tfl = millard_curves(params)
    e0 = params.get("tendon_force_length", {}).get("strain_at_one_norm_force", 0.049)
    lab = f"millard2012[{name}]"

    strains = np.linspace(-0.2 * e0, 2.0 * e0, n)
    checks.add(f"{lab}.tendon_force", tol, fam, params, "tendon_force", strains,
               [tfl.calcValue(1 + e) for e in strains])
    checks.add(f"{lab}.tendon_force_slope", tol, fam, params, "tendon_force_slope", strains,
               [tfl.calcDerivative(1 + e, 1) for e in strains])
    pos = strains[strains > 1e-4 * e0]
    checks.add(f"{lab}.tendon_strain (inverse, round trip)", tol, fam, params, "tendon_strain",
               [tfl.calcValue(1 + e) for e in pos], pos)

    lengths = np.linspace(0.3, 2.0, n)
    checks.add(f"{lab}.active_force_length", tol, fam, params, "active_force_length", lengths,
               [afl.calcValue(l) for l in lengths])
    checks.add(f"{lab}.active_force_length_slope", tol, fam, params, "active_force_length_slope", lengths,
               [afl.calcDerivative(l, 1) for l in lengths])
    checks.add(f"{lab}.passive_force_length", tol, fam, params, "passive_force_length", lengths,
               [ffl.calcValue(l) for l in lengths])
    checks.add(f"{lab}.passive_force_length_slope", tol, fam, params, "passive_force_length_slope", lengths,
               [ffl.calcDerivative(l, 1) for l in lengths])

    vs = np.linspace(-1.2, 1.2, n)
    checks.add(f"{lab}.force_velocity", tol, fam, params, "force_velocity", vs, [fvc.calcValue(v) for v in vs])
    checks.add(f"{lab}.force_velocity_slope", tol, fam, params, "force_velocity_slope", vs,
               [fvc.calcDerivative(v, 1) for v in vs])
    inner = np.linspace(-0.999, 0.999, n)
    checks.add(f"{lab}.force_velocity_inverse (round trip)", tol, fam, params, "force_velocity_inverse",
               [fvc.calcValue(v) for v in inner], inner)
    args = fv_args(params.get("force_velocity", {}))
    if args[0] > 0 and args[3] > 0:
        inv = osim.ForceVelocityInverseCurve(*args)
        fmax_e = args[5]
        mults = np.linspace(-0.05, fmax_e + 0.05, n)
        checks.add(f"{lab}.force_velocity_inverse (ForceVelocityInverseCurve)", tol, fam, params,
                   "force_velocity_inverse", mults, [inv.calcValue(f) for f in mults])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=201, help="points per curve (>= 200)")
    n = ap.parse_args().points
    osim.Logger.setLevelString("error")
    checks = Checks()

    thelen_checks(checks, "OpenSim 4.6 defaults", {}, n)
    thelen_checks(checks, "shoulder: eps0 0.033, kPE 5", {
        "fmax_tendon_strain": 0.033, "fmax_muscle_strain": 0.6, "kshape_active": 0.45, "kshape_passive": 5.0,
        "af": 0.25, "flen": 1.4, "minimum_activation": 0.01}, n)
    thelen_checks(checks, "Af 0.3, Flen 1.8, theta 0.9", {
        "fmax_tendon_strain": 0.05, "kshape_active": 0.5, "kshape_passive": 4.0, "af": 0.3, "flen": 1.8,
        "fv_linear_extrap_threshold": 0.9, "minimum_activation": 0.05}, n)
    pennation_checks(checks, n)
    contract_checks(checks, n)

    degroote_checks(checks, "OpenSim 4.6 defaults", {}, n)
    degroote_checks(checks, "eps0 0.033, passive 0.7, width 1.5", {
        "tendon_strain_at_one_norm_force": 0.033, "passive_fiber_strain_at_one_norm_force": 0.7,
        "active_force_width_scale": 1.5}, n)

    millard_checks(checks, "OpenSim 4.6 defaults", {}, n)
    with open(MOBL) as fh:
        curves = json.load(fh)["DELT1"]["curves"]
    mobl = {"active_force_length": curves["ActiveForceLengthCurve"],
            "force_velocity": curves["ForceVelocityCurve"],
            "fiber_force_length": curves["FiberForceLengthCurve"],
            "tendon_force_length": curves["TendonForceLengthCurve"]}
    millard_checks(checks, "MoBL-ARMS", mobl, n)
    millard_checks(checks, "FV end slopes 0.1, fE 1.8", {
        "force_velocity": {"concentric_slope_at_vmax": 0.1, "concentric_slope_near_vmax": 0.3,
                           "isometric_slope": 4.0, "eccentric_slope_at_vmax": 0.1,
                           "eccentric_slope_near_vmax": 0.2, "max_eccentric_velocity_force_multiplier": 1.8,
                           "concentric_curviness": 0.3, "eccentric_curviness": 0.75},
        "fiber_force_length": {"strain_at_zero_force": 0.05, "strain_at_one_norm_force": 0.6},
        "tendon_force_length": {"strain_at_one_norm_force": 0.033}}, n)

    ok = checks.run()
    print("all curves agree with OpenSim %s" % osim.__version__ if ok else "DISAGREEMENT with OpenSim")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
