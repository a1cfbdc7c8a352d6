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
//!   the one root of a monotone function, found by bracketing ([`rate_bounds_provisional`]
//!   gives the box with the bracket's upper end in its place, for the QP resolvers);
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
/// from a bracket that is already tight; three or four suffice, this only bounds the loop).
const FLOOR_MAX_ITER: usize = 60;

/// Where the floor's root is accepted: the window's end tension exceeds the floor by at most
/// this fraction of `F_max` (an activation error of about this much; 1e-9 is far below the
/// reports' tolerance, [`crate::report::LIMIT_TOLERANCE`]).
pub const FLOOR_FORCE_TOL: f64 = 1e-9;

/// The tension window's activation floor for one muscle: `G(u) = Φ(S + h(dL/dt + u)) −
/// F_a(a_min, x − h u, u)`, increasing in `u` (module docs).
#[derive(Clone, Copy)]
struct Floor<'a> {
    hill: &'a HillMuscle,
    a_min: f64,
    s: f64,
    x: f64,
    l_rate: f64,
    h: f64,
}

impl Floor<'_> {
    /// `F_a(a_min, x − h u, u)` (N).
    fn floor(&self, u: f64) -> f64 {
        self.hill.force_at_activation(self.a_min, self.x - self.h * u, u)
    }

    /// The window-end tension at rate `u` (N).
    fn tension(&self, u: f64) -> f64 {
        self.hill.force(self.s + self.h * (self.l_rate + u))
    }

    /// `G(u)` and the floor it subtracts (N).
    fn g_floor(&self, u: f64) -> (f64, f64) {
        let f = self.floor(u);
        (self.tension(u) - f, f)
    }

    /// The rate whose window-end tension is `phi` (m/s).
    fn rate_for(&self, phi: f64) -> f64 {
        (self.hill.tendon_length(phi) - self.s) / self.h - self.l_rate
    }
}

/// Where the floor's root lies in `[lo, hi]`: the first steps of [`activation_floor_rate`].
#[derive(Clone, Copy)]
enum FloorStart {
    /// The root: `lo` when `G(lo) ≥ 0` (the floor does not bind), `+∞` when `G(hi) < 0`.
    Root(f64),
    /// `G(a) < 0 ≤ G(b)` with the floor at `b`: the root lies in `(a, b]`.
    Bracket { a: f64, ga: f64, b: f64, gb: f64, floor_b: f64 },
}

/// The bracket of the floor's root. It starts tight: the rate `c` whose window-end tension
/// equals the floor at `lo` has `G(c) ≥ 0` (the floor only falls as `u` grows).
fn floor_start(fl: &Floor, lo: f64, hi: f64) -> FloorStart {
    let floor_lo = fl.floor(lo);
    let ga = fl.tension(lo) - floor_lo;
    if ga >= 0.0 || ga.is_nan() {
        return FloorStart::Root(lo);
    }
    let c = fl.rate_for(floor_lo);
    let mut b = if c > lo && c < hi { c } else { hi };
    let (mut gb, mut floor_b) = fl.g_floor(b);
    // NaN counts as not reached.
    let reached = |gv: f64| gv >= 0.0;
    if !reached(gb) && b < hi {
        b = hi;
        (gb, floor_b) = fl.g_floor(hi);
    }
    if !reached(gb) || !b.is_finite() {
        return FloorStart::Root(f64::INFINITY);
    }
    FloorStart::Bracket { a: lo, ga, b, gb, floor_b }
}

/// The least rate `u` in `[lo, hi]` at which the tension at the window's end is at least the
/// force at activation `a_min` there, from its bracket `start` ([`floor_start`]): the root of
/// the increasing `G` ([`Floor`]). `lo` when
/// `G(lo) ≥ 0` (the floor does not bind), `+∞` when `G(hi) < 0` (no rate in the box reaches
/// it: the box collapses onto `hi` and the muscle is reported conflicting), otherwise a rate
/// where `0 ≤ G ≤ FLOOR_FORCE_TOL F_max`.
///
/// From the bracket `(lo, c]` of [`floor_start`], one step of `T(u) = rate_for(floor(u))`
/// from `c` gives its other end: `T` maps a rate where `G ≥ 0` to one where `G ≤ 0` (the
/// floor falls as `u` grows while the tension rises) and contracts towards the root. Then
/// Illinois regula falsi on `G − tol/2`, halving the weight of an end that stays twice, until
/// a rate with `0 ≤ G ≤ tol` is met: aiming at the middle of the accepted band lets the
/// iterates reach it from either side (regula falsi approaches a root from one side, and the
/// side of `G < 0` is not accepted).
fn activation_floor_rate(fl: &Floor, start: FloorStart) -> f64 {
    let (mut a, mut ga, mut b, mut gb, floor_b) = match start {
        FloorStart::Root(r) => return r,
        FloorStart::Bracket { a, ga, b, gb, floor_b } => (a, ga, b, gb, floor_b),
    };
    let tol = FLOOR_FORCE_TOL * fl.hill.f_max;
    let accepted = |gv: f64| (0.0..=tol).contains(&gv);
    if accepted(gb) {
        return b;
    }
    let d = fl.rate_for(floor_b);
    if d > a && d < b {
        let (gd, _) = fl.g_floor(d);
        if accepted(gd) {
            return d;
        } else if gd >= 0.0 {
            (b, gb) = (d, gd);
        } else if !gd.is_nan() {
            (a, ga) = (d, gd);
        }
    }
    let target = 0.5 * tol;
    let (mut ha, mut hb) = (ga - target, gb - target);
    let mut side = 0;
    for _ in 0..FLOOR_MAX_ITER {
        if b - a <= 4.0 * f64::EPSILON * (a.abs() + b.abs()) {
            break;
        }
        let mut m = b - hb * (b - a) / (hb - ha);
        if !(m > a && m < b) {
            m = 0.5 * (a + b);
        }
        let (gm, _) = fl.g_floor(m);
        if accepted(gm) {
            return m;
        }
        if gm >= 0.0 {
            (b, hb) = (m, gm - target);
            if side == 1 {
                ha *= 0.5;
            }
            side = 1;
        } else {
            (a, ha) = (m, gm - target);
            if side == -1 {
                hb *= 0.5;
            }
            side = -1;
        }
    }
    b
}

/// How [`rate_bounds_provisional`] left a box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxKind {
    /// The box of [`rate_bounds`].
    Exact,
    /// The same upper bound; the lower bound is the floor bracket's upper end, at or above
    /// the exact bound (the box is inside the exact one). A solution off this lower bound is
    /// a solution with the exact box too.
    ProvisionalFloor,
}

/// The box `[lo, hi]` on `u` for one muscle with tendon length `s` (m), force `phi` (N),
/// contractile length `x = L − S` (m) and path-length rate `l_rate` (m/s), over look-ahead
/// `h` (s).
pub fn rate_bounds(hill: &HillMuscle, lim: &MuscleLimits, s: f64, phi: f64, x: f64, l_rate: f64, h: f64) -> RateBox {
    rate_bounds_with(hill, lim, s, phi, x, l_rate, h, true).0
}

/// [`rate_bounds`], except where the activation floor would be the box's lower bound: the
/// floor's root is not searched and the box's lower bound is the upper end of its bracket
/// ([`BoxKind::ProvisionalFloor`]). A QP over such boxes has the exact boxes' solution when
/// no provisional lower bound is active at its solution (the exact box only adds points away
/// from an inactive bound of a convex problem); where one is, [`rate_bounds`] gives the box.
pub fn rate_bounds_provisional(
    hill: &HillMuscle,
    lim: &MuscleLimits,
    s: f64,
    phi: f64,
    x: f64,
    l_rate: f64,
    h: f64,
) -> (RateBox, BoxKind) {
    rate_bounds_with(hill, lim, s, phi, x, l_rate, h, false)
}

#[allow(clippy::too_many_arguments)]
fn rate_bounds_with(
    hill: &HillMuscle,
    lim: &MuscleLimits,
    s: f64,
    phi: f64,
    x: f64,
    l_rate: f64,
    h: f64,
    exact: bool,
) -> (RateBox, BoxKind) {
    // The fibre's f_L, cos α and F_PE at x, once for every bound below that is at x.
    let demand = hill.active_demand(phi, x);
    let mut b = RateBox {
        lo: -lim.lengthening_max_per_l_opt * hill.l_opt,
        hi: SHORTENING_MARGIN * hill.max_shortening_rate_given(&demand),
        conflict: false,
    };
    let band = lim.window_margin * hill.f_max;
    let (f_lo, f_hi) = (lim.force_min(hill), lim.force_max(hill));
    let s_lo = hill.tendon_length(if f_hi - f_lo > 4.0 * band { f_lo + band } else { f_lo });
    let s_hi = hill.tendon_length(if f_hi - f_lo > 4.0 * band { f_hi - band } else { f_hi });
    intersect(&mut b, (s_lo - s) / h - l_rate, (s_hi - s) / h - l_rate);
    // A provisional floor: the bracket's end in the box, and what the exact floor needs (the
    // floor, its bracket and the box before it).
    let mut provisional = None;
    if lim.a_min > 0.0 || !hill.is_slack_when_inactive() {
        let fl = Floor { hill, a_min: lim.a_min + lim.window_margin, s, x, l_rate, h };
        let start = floor_start(&fl, b.lo, b.hi);
        let floor = match (exact, start) {
            (false, FloorStart::Bracket { b: end, .. }) => {
                provisional = Some((end, fl, start, b));
                end
            }
            _ => activation_floor_rate(&fl, start),
        };
        intersect(&mut b, floor, f64::INFINITY);
    }
    if demand.z > 0.0 {
        let hi_a = hill.rate_at_activation_given(&demand, x, lim.a_max);
        let lo_a =
            if lim.a_min > 0.0 { hill.rate_at_activation_given(&demand, x, lim.a_min) } else { f64::NEG_INFINITY };
        if let Some((end, fl, start, before)) = provisional {
            if !(hi_a >= end && lo_a <= b.hi) {
                // Below the bracket's end the exact box may or may not conflict with the
                // activation box, and above the tension window it conflicts either way: the
                // exact floor decides.
                b = before;
                intersect(&mut b, activation_floor_rate(&fl, start), f64::INFINITY);
                provisional = None;
            } else if lo_a >= end {
                // The activation bound is the lower bound either way.
                provisional = None;
            }
        }
        intersect(&mut b, lo_a, hi_a);
    }
    (b, if provisional.is_some() { BoxKind::ProvisionalFloor } else { BoxKind::Exact })
}
