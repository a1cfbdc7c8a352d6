//! Physiological limits turned into box bounds on the CE rates `u`, rebuilt at every
//! evaluation from the current state (method.md §3):
//!
//! * **rate limits**: `−u_len,max ≤ u < V_m`;
//! * **tension window** over a look-ahead `h`:
//!   `Φ⁻¹(Φ_min) ≤ S + h (dL/dt + u) ≤ Φ⁻¹(Φ_max)`, and at the window's end the tension is at
//!   least what the muscle produces at `a = a_min` there,
//!   `Φ(S + h (dL/dt + u)) ≥ F_a(a_min, x − h u, u)` ([`HillMuscle::force_at_activation`]:
//!   at `a_min = 0` the passive force and, in the damped families, the damping force at the
//!   rate `u`). Below that floor the fibre would need a negative activation (OpenSim's
//!   passive fibre cannot be pushed below its passive force). The floor grows as `u` falls
//!   (a longer fibre, more damping) while the tension falls, so it bounds `u` from below at
//!   the one root of a monotone function, found by bracketing;
//! * **activation bounds** `a_min ≤ a ≤ a_max` with `a = z/g(u)`,
//!   `z = (Φ − F_PE)/(F_max f_L(L_CE))` and `g` strictly decreasing:
//!   `a ≤ a_max ⇔ u ≤ g⁻¹(z/a_max)`, `a ≥ a_min ⇔ u ≥ g⁻¹(z/a_min)` (open when
//!   `z/a_min ≥ g_max`). When `z ≤ 0` the force is carried passively and no activation bound
//!   applies (the tension window's floor keeps the force above that). The edges come from
//!   [`HillMuscle::rate_at_activation`], which also accounts for
//!   pennation, fibre damping and Thelen's activation-dependent speed in OpenSim's families.
//!
//! The boxes are intersected in priority order rate → tension → activation; a box that does
//! not overlap the running intersection is not applied (the bound collapses onto the nearest
//! edge) and the muscle is reported as conflicting.

use crate::model::{HillMuscle, MuscleLimits};

/// Fraction of `V_m` the shortening rate may reach (`g(V_m) = 0` makes `a` unbounded there).
pub const SHORTENING_MARGIN: f64 = 1.0 - 1e-6;

/// The box on one muscle's rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateBox {
    /// Lower bound (m/s).
    pub lo: f64,
    /// Upper bound (m/s).
    pub hi: f64,
    /// Some bound could not be applied because it did not overlap the higher-priority ones.
    pub conflict: bool,
}

fn intersect(b: &mut RateBox, lo: f64, hi: f64) {
    let (nlo, nhi) = (b.lo.max(lo), b.hi.min(hi));
    if nlo <= nhi {
        b.lo = nlo;
        b.hi = nhi;
    } else {
        // Collapse onto the edge of the current box nearest to the requested one.
        let p = if hi < b.lo { b.lo } else { b.hi };
        b.lo = p;
        b.hi = p;
        b.conflict = true;
    }
}

/// Bracketing iterations of the tension window's activation floor (Illinois regula falsi
/// from a bracket that is already tight; two or three suffice, this only bounds the loop).
const FLOOR_MAX_ITER: usize = 60;

/// Where the floor's root is accepted: the window's end tension exceeds the floor by at most
/// this fraction of `F_max` (an activation error of about this much; 1e-9 is far below the
/// reports' tolerance, [`crate::report::LIMIT_TOLERANCE`]).
pub const FLOOR_FORCE_TOL: f64 = 1e-9;

/// The least rate `u` in `[lo, hi]` at which the tension at the window's end is at least the
/// force at activation `a_min` there: the root of the increasing
/// `G(u) = Φ(S + h(dL/dt + u)) − F_a(a_min, x − h u, u)`. `lo` when `G(lo) ≥ 0` (the floor does
/// not bind), `+∞` when `G(hi) < 0` (no rate in the box reaches it: the box collapses onto
/// `hi` and the muscle is reported conflicting), otherwise a rate where
/// `0 ≤ G ≤ FLOOR_FORCE_TOL F_max`.
///
/// The bracket starts tight: the rate `c` whose window-end tension equals the floor at `lo`
/// has `G(c) ≥ 0` (the floor only falls as `u` grows), and lies within the floor's change
/// over `[lo, c]` of the root, which is small (the passive fibre is much softer than the
/// tendon, and the damping small): regula falsi on `[lo, c]` then converges in a few steps.
#[allow(clippy::too_many_arguments)]
fn activation_floor_rate(hill: &HillMuscle, a_min: f64, s: f64, x: f64, l_rate: f64, h: f64, lo: f64, hi: f64) -> f64 {
    let floor = |u: f64| hill.force_at_activation(a_min, x - h * u, u);
    let g = |u: f64| hill.force(s + h * (l_rate + u)) - floor(u);
    // G(lo), keeping the floor at lo for the bracket below.
    let floor_lo = floor(lo);
    let (mut a, mut ga) = (lo, hill.force(s + h * (l_rate + lo)) - floor_lo);
    if ga >= 0.0 || ga.is_nan() {
        return lo;
    }
    let c = (hill.tendon_length(floor_lo) - s) / h - l_rate;
    let (mut b, mut gb) = if c > lo && c < hi { (c, g(c)) } else { (hi, g(hi)) };
    // NaN counts as not reached.
    let reached = |gv: f64| gv >= 0.0;
    if !reached(gb) && b < hi {
        (b, gb) = (hi, g(hi));
    }
    if !reached(gb) || !b.is_finite() {
        return f64::INFINITY;
    }
    let tol = FLOOR_FORCE_TOL * hill.f_max;
    let mut side = 0;
    for _ in 0..FLOOR_MAX_ITER {
        if gb <= tol || b - a <= 4.0 * f64::EPSILON * (a.abs() + b.abs()) {
            break;
        }
        // Illinois: regula falsi, halving the weight of an end that stays twice.
        let mut m = b - gb * (b - a) / (gb - ga);
        if !(m > a && m < b) {
            m = 0.5 * (a + b);
        }
        let gm = g(m);
        if gm >= 0.0 {
            (b, gb) = (m, gm);
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        } else {
            (a, ga) = (m, gm);
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
    }
    b
}

/// The box `[lo, hi]` on `u` for one muscle with tendon length `s` (m), force `phi` (N),
/// contractile length `x = L − S` (m) and path-length rate `l_rate` (m/s), over look-ahead
/// `h` (s).
pub fn rate_bounds(hill: &HillMuscle, lim: &MuscleLimits, s: f64, phi: f64, x: f64, l_rate: f64, h: f64) -> RateBox {
    let mut b = RateBox {
        lo: -lim.lengthening_max_per_l_opt * hill.l_opt,
        hi: SHORTENING_MARGIN * hill.max_shortening_rate(x),
        conflict: false,
    };
    let band = lim.window_margin * hill.f_max;
    let (f_lo, f_hi) = (lim.force_min(hill), lim.force_max(hill));
    let s_lo = hill.tendon_length(if f_hi - f_lo > 4.0 * band { f_lo + band } else { f_lo });
    let s_hi = hill.tendon_length(if f_hi - f_lo > 4.0 * band { f_hi - band } else { f_hi });
    intersect(&mut b, (s_lo - s) / h - l_rate, (s_hi - s) / h - l_rate);
    if lim.a_min > 0.0 || !hill.is_slack_when_inactive() {
        let floor = activation_floor_rate(hill, lim.a_min + lim.window_margin, s, x, l_rate, h, b.lo, b.hi);
        intersect(&mut b, floor, f64::INFINITY);
    }
    let z = hill.normalised_active_force(phi, x);
    if z > 0.0 {
        let hi_a = hill.rate_at_activation_given_z(phi, x, z, lim.a_max);
        let lo_a =
            if lim.a_min > 0.0 { hill.rate_at_activation_given_z(phi, x, z, lim.a_min) } else { f64::NEG_INFINITY };
        intersect(&mut b, lo_a, hi_a);
    }
    b
}
