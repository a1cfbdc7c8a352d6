//! Physiological limits turned into box bounds on the CE rates `u`, rebuilt at every
//! evaluation from the current state (method.md §3):
//!
//! * **rate limits**: `−u_len,max ≤ u < V_m`;
//! * **tension window** over a look-ahead `h`:
//!   `Φ⁻¹(Φ_min) ≤ S + h (dL/dt + u) ≤ Φ⁻¹(Φ_max)`;
//! * **activation bounds** `a_min ≤ a ≤ a_max` with `a = z/g(u)`,
//!   `z = (Φ − F_PE)/(F_max f_L(L_CE))` and `g` strictly decreasing:
//!   `a ≤ a_max ⇔ u ≤ g⁻¹(z/a_max)`, `a ≥ a_min ⇔ u ≥ g⁻¹(z/a_min)` (open when
//!   `z/a_min ≥ g_max`). When `z ≤ 0` the force is carried passively and no activation bound
//!   applies. The edges come from [`HillMuscle::rate_at_activation`], which also accounts for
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

/// The box `[lo, hi]` on `u` for one muscle with tendon length `s` (m), force `phi` (N),
/// contractile length `x = L − S` (m) and path-length rate `l_rate` (m/s), over look-ahead
/// `h` (s).
pub fn rate_bounds(hill: &HillMuscle, lim: &MuscleLimits, s: f64, phi: f64, x: f64, l_rate: f64, h: f64) -> RateBox {
    let mut b = RateBox {
        lo: -lim.lengthening_max_per_l_opt * hill.l_opt,
        hi: SHORTENING_MARGIN * hill.max_shortening_rate(x),
        conflict: false,
    };
    let s_lo = hill.tendon_length(lim.force_min(hill));
    let s_hi = hill.tendon_length(lim.force_max(hill));
    intersect(&mut b, (s_lo - s) / h - l_rate, (s_hi - s) / h - l_rate);
    let z = hill.normalised_active_force(phi, x);
    if z > 0.0 {
        let hi_a = hill.rate_at_activation_given_z(phi, x, z, lim.a_max);
        let lo_a =
            if lim.a_min > 0.0 { hill.rate_at_activation_given_z(phi, x, z, lim.a_min) } else { f64::NEG_INFINITY };
        intersect(&mut b, lo_a, hi_a);
    }
    b
}
