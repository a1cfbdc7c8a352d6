//! The OpenSim curve families ([`crate::model::curves`]) behind the muscle contract, with
//! pennation at constant fibre thickness.
//!
//! With `h = L_opt sin α_opt` and the contractile length along the line `x = L_MT − S`:
//! * fibre length `L_M = √(x² + h²)`, `cos α = x / L_M`, `l̃ = L_M / L_opt`;
//! * fibre velocity `v_M = −u cos α` (differentiate `L_M² = x² + h²`), `ṽ = v_M / V_max`;
//! * tendon `Φ(S) = F_max f̃_T((S − L_slack)/L_slack)`;
//! * force balance `Φ = F_max (a f_L f_V + f_PE + β ṽ) cos α` (`β` the family's fibre
//!   damping), so with `z = (Φ/cos α − F_PE)/(F_max f_L)`: `a = (z − β ṽ/f_L)/f_V(ṽ)`.
//!   For Thelen 2003 `f_V` also depends on `a` (its speed scales with `0.25 + 0.75 a`), and
//!   `a` solves `a f_V(ṽ; a) = z` (`Thelen2003::activation_for`).

use super::HillMuscle;
use crate::model::curves::{DeGroote2016, Millard2012, Schutte1993, Thelen2003};
use serde::Serialize;

/// Newton/bisection iterations for the damped velocity (terminates the loop; a few suffice).
const MAX_ITER: usize = 200;

/// What the contract needs of an OpenSim family, in normalised quantities.
pub trait Family {
    /// `f̃_T(ε)`.
    fn tendon_force(&self, strain: f64) -> f64;
    /// `df̃_T/dε`.
    fn tendon_force_slope(&self, strain: f64) -> f64;
    /// `(f̃_T(ε), df̃_T/dε)`, the values of the two methods above (a family whose curve is
    /// inverted to be evaluated does the inversion once).
    fn tendon_force_value_slope(&self, strain: f64) -> (f64, f64) {
        (self.tendon_force(strain), self.tendon_force_slope(strain))
    }
    /// `ε(f̃_T)`.
    fn tendon_strain(&self, force: f64) -> f64;
    /// `f_L(l̃)`.
    fn active_force_length(&self, l: f64) -> f64;
    /// `f_PE(l̃)`.
    fn passive_force_length(&self, l: f64) -> f64;
    /// `f_V(ṽ)` (Thelen: at full activation).
    fn force_velocity(&self, v: f64) -> f64;
    /// `(f_V(ṽ), df_V/dṽ)` (Thelen: at full activation).
    fn force_velocity_value_slope(&self, v: f64) -> (f64, f64);
    /// `f_V⁻¹` (Thelen: at full activation).
    fn force_velocity_inverse(&self, fv: f64) -> f64;
    /// OpenSim's `minimum_activation`.
    fn minimum_activation(&self) -> f64;
    /// The eccentric ceiling of `f_V`.
    fn max_eccentric_multiplier(&self) -> f64;
    /// Fibre damping `β`.
    fn fiber_damping(&self) -> f64;

    /// The active force per unit `F_max f_L` at activation `a` and normalised velocity `v`:
    /// `a f_V(ṽ)` (Thelen: `a f_V(ṽ; a)`, its speed scales with activation).
    fn active_factor(&self, a: f64, v: f64) -> f64 {
        a * self.force_velocity(v)
    }

    /// The activation at which the fibre carries normalised active demand `z` (see the module
    /// docs) at normalised velocity `v`, with active force–length factor `f_l`.
    fn activation(&self, z: f64, v: f64, f_l: f64) -> f64 {
        (z - self.fiber_damping() * v / f_l) / self.force_velocity(v)
    }

    /// The normalised velocity at which [`Family::activation`] equals `a` (> 0): the root of
    /// `a f_V(ṽ) + (β/f_L) ṽ = z`, strictly increasing in `ṽ`.
    fn velocity_at_activation(&self, z: f64, a: f64, f_l: f64) -> f64 {
        damped_velocity(self, z, a, f_l)
    }
}

/// [`Family::velocity_at_activation`] by Newton's method on `f_V` (the default, for any family).
fn damped_velocity<F: Family + ?Sized>(c: &F, z: f64, a: f64, f_l: f64) -> f64 {
    if a <= 0.0 {
        return f64::NEG_INFINITY;
    }
    let k = c.fiber_damping() / f_l;
    let v0 = c.force_velocity_inverse(z / a);
    if k == 0.0 || !v0.is_finite() {
        return v0;
    }
    // The bracket from one evaluation: `f_V` is non-decreasing, so `g(v) ≤ g(v₀) − k(v₀ − v)`
    // below `v₀` and `g(v) ≥ g(v₀) + k(v − v₀)` above it: the root lies between `v₀` and
    // `v₀ − g(v₀)/k`. Then Newton's method kept inside the shrinking bracket, with a
    // bisection step whenever Newton would leave it (`g` is C¹ and strictly increasing,
    // `g′ = a f_V′ + k ≥ k > 0`), ended when Newton's step is round-off (a bisection step
    // from a converged `v` would only walk back to it) or the bracket is. The evaluation
    // at `v₀` gives the bracket and the first Newton step.
    let (mut f, mut df) = c.force_velocity_value_slope(v0);
    let g0 = a * f + k * v0 - z;
    if g0 == 0.0 {
        return v0;
    }
    let far = v0 - g0 / k;
    let (mut lo, mut hi) = if g0 > 0.0 { (far, v0) } else { (v0, far) };
    let mut v = v0;
    for _ in 0..MAX_ITER {
        let gv = a * f + k * v - z;
        if gv == 0.0 {
            return v;
        }
        if gv < 0.0 {
            lo = v;
        } else {
            hi = v;
        }
        let tol = 4.0 * f64::EPSILON * v.abs().max(1.0);
        let newton = v - gv / (a * df + k);
        if (newton - v).abs() <= tol {
            return newton;
        }
        v = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if hi - lo <= tol {
            break;
        }
        (f, df) = c.force_velocity_value_slope(v);
    }
    v
}

macro_rules! forward_family {
    ($t:ty) => {
        fn tendon_force(&self, strain: f64) -> f64 {
            <$t>::tendon_force(self, strain)
        }
        fn tendon_force_slope(&self, strain: f64) -> f64 {
            <$t>::tendon_force_slope(self, strain)
        }
        fn tendon_strain(&self, force: f64) -> f64 {
            <$t>::tendon_strain(self, force)
        }
        fn active_force_length(&self, l: f64) -> f64 {
            <$t>::active_force_length(self, l)
        }
        fn passive_force_length(&self, l: f64) -> f64 {
            <$t>::passive_force_length(self, l)
        }
        fn force_velocity(&self, v: f64) -> f64 {
            <$t>::force_velocity(self, v)
        }
        fn force_velocity_value_slope(&self, v: f64) -> (f64, f64) {
            <$t>::force_velocity_value_slope(self, v)
        }
        fn force_velocity_inverse(&self, fv: f64) -> f64 {
            <$t>::force_velocity_inverse(self, fv)
        }
        fn minimum_activation(&self) -> f64 {
            <$t>::minimum_activation(self)
        }
        fn max_eccentric_multiplier(&self) -> f64 {
            <$t>::max_eccentric_multiplier(self)
        }
        fn fiber_damping(&self) -> f64 {
            <$t>::fiber_damping(self)
        }
    };
}

impl Family for Thelen2003 {
    forward_family!(Thelen2003);

    fn active_factor(&self, a: f64, v: f64) -> f64 {
        a * self.force_velocity_at(v, a)
    }

    fn activation(&self, z: f64, v: f64, _f_l: f64) -> f64 {
        self.activation_for(z, v)
    }

    fn velocity_at_activation(&self, z: f64, a: f64, _f_l: f64) -> f64 {
        if a <= 0.0 {
            return f64::NEG_INFINITY;
        }
        self.force_velocity_inverse_at(z / a, a)
    }
}

impl Family for DeGroote2016 {
    forward_family!(DeGroote2016);
}

impl Family for Millard2012 {
    forward_family!(Millard2012);

    fn tendon_force_value_slope(&self, strain: f64) -> (f64, f64) {
        Millard2012::tendon_force_value_slope(self, strain)
    }

    /// The damped balance's root in one inversion of the force–velocity curve's combination
    /// (`Millard2012::damped_force_velocity_inverse`); the default's Newton iteration where
    /// the damping or the inputs are not finite positive numbers.
    fn velocity_at_activation(&self, z: f64, a: f64, f_l: f64) -> f64 {
        let k = self.fiber_damping() / f_l;
        if a > 0.0 && a.is_finite() && k > 0.0 && k.is_finite() && z.is_finite() {
            self.damped_force_velocity_inverse(a, k, z)
        } else {
            damped_velocity(self, z, a, f_l)
        }
    }
}

impl Family for Schutte1993 {
    forward_family!(Schutte1993);

    /// The damped balance's root in closed form (OpenSim's `calcFiberVelocity`: it is a
    /// quadratic on each branch), where the default's bracket needs a finite `f_V⁻¹`.
    fn velocity_at_activation(&self, z: f64, a: f64, f_l: f64) -> f64 {
        if a <= 0.0 {
            return f64::NEG_INFINITY;
        }
        self.damped_velocity(a, f_l, z * f_l)
    }
}

/// One OpenSim family with its parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum OpenSimFamily {
    /// Thelen 2003 ([`crate::model::curves::thelen2003`]).
    #[serde(rename = "thelen2003")]
    Thelen2003(Thelen2003),
    /// De Groote–Fregly 2016 ([`crate::model::curves::degroote2016`]).
    #[serde(rename = "degroote2016")]
    DeGroote2016(DeGroote2016),
    /// Millard 2012 ([`crate::model::curves::millard2012`]).
    #[serde(rename = "millard2012")]
    Millard2012(Box<Millard2012>),
    /// Schutte 1993 ([`crate::model::curves::schutte1993`]).
    #[serde(rename = "schutte1993")]
    Schutte1993(Box<Schutte1993>),
}

/// The curves of a muscle of an OpenSim family: the family and the pennation at `L_opt`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OpenSimCurves {
    /// The family and its parameters.
    pub family: OpenSimFamily,
    /// Pennation angle at the optimal fibre length `α_opt` (rad, in [0, π/2)).
    pub pennation_rad: f64,
}

impl OpenSimCurves {
    /// The family's curves.
    pub fn curves(&self) -> &dyn Family {
        match &self.family {
            OpenSimFamily::Thelen2003(c) => c,
            OpenSimFamily::DeGroote2016(c) => c,
            OpenSimFamily::Millard2012(c) => c.as_ref(),
            OpenSimFamily::Schutte1993(c) => c.as_ref(),
        }
    }

    /// `(l̃, cos α)` at contractile length `x` along the line (m).
    fn fibre(&self, m: &HillMuscle, x: f64) -> (f64, f64) {
        let l_m = self.fibre_length(m, x);
        if l_m > 0.0 {
            (l_m / m.l_opt, (x / l_m).clamp(0.0, 1.0))
        } else {
            (0.0, 1.0)
        }
    }

    /// Fibre length `L_M = √(x² + h²)` (m) at contractile length `x` along the line.
    pub(crate) fn fibre_length(&self, m: &HillMuscle, x: f64) -> f64 {
        x.hypot(m.l_opt * self.pennation_rad.sin())
    }

    /// Tendon strain at tendon length `s` (m).
    fn strain(m: &HillMuscle, s: f64) -> f64 {
        (s - m.l_slack) / m.l_slack
    }

    /// `Φ(S) = F_max f̃_T(ε)` (N).
    pub fn tendon_force(&self, m: &HillMuscle, s: f64) -> f64 {
        m.f_max * self.curves().tendon_force(Self::strain(m, s))
    }

    /// `Φ′(S) = (F_max/L_slack) df̃_T/dε` (N/m).
    pub fn tendon_force_slope(&self, m: &HillMuscle, s: f64) -> f64 {
        m.f_max / m.l_slack * self.curves().tendon_force_slope(Self::strain(m, s))
    }

    /// `(Φ(S), Φ′(S))` (N, N/m): the values of [`OpenSimCurves::tendon_force`] and
    /// [`OpenSimCurves::tendon_force_slope`] from one curve evaluation.
    pub fn tendon_force_and_slope(&self, m: &HillMuscle, s: f64) -> (f64, f64) {
        let (f, df) = self.curves().tendon_force_value_slope(Self::strain(m, s));
        (m.f_max * f, m.f_max / m.l_slack * df)
    }

    /// `S = L_slack (1 + ε(Φ/F_max))` (m), `Φ` clamped at 0.
    pub fn tendon_length(&self, m: &HillMuscle, phi: f64) -> f64 {
        m.l_slack * (1.0 + self.curves().tendon_strain(phi.max(0.0) / m.f_max))
    }

    /// `f_L(l̃)` at contractile length `x`.
    pub fn force_length(&self, m: &HillMuscle, x: f64) -> f64 {
        self.curves().active_force_length(self.fibre(m, x).0)
    }

    /// `F_PE = F_max f_PE(l̃)` (N) at contractile length `x`.
    pub fn parallel_force(&self, m: &HillMuscle, x: f64) -> f64 {
        m.f_max * self.curves().passive_force_length(self.fibre(m, x).0)
    }

    /// The rigid-tendon fibre at contractile length `x` (m) lengthening at `x_rate` (m/s):
    /// `(L_M, cos α, f_L(l̃), f_V(ṽ), F_PE(l̃))` with `ṽ = ẋ cos α / V_max`, from one
    /// `(l̃, cos α)` (each value as [`OpenSimCurves::fibre_length`], `force_length`,
    /// `force_velocity` at `u = −ẋ` and `parallel_force` give it, to the bit).
    pub(crate) fn fibre_at(&self, m: &HillMuscle, x: f64, x_rate: f64) -> [f64; 5] {
        let l_m = self.fibre_length(m, x);
        let (l, cos) = if l_m > 0.0 { (l_m / m.l_opt, (x / l_m).clamp(0.0, 1.0)) } else { (0.0, 1.0) };
        let c = self.curves();
        [
            l_m,
            cos,
            c.active_force_length(l),
            c.force_velocity(x_rate * cos / m.v_max),
            m.f_max * c.passive_force_length(l),
        ]
    }

    /// `cos α` at contractile length `x`.
    pub fn cos_pennation(&self, m: &HillMuscle, x: f64) -> f64 {
        self.fibre(m, x).1
    }

    /// `ṽ = −u cos α / V_max` at shortening rate `u` along the line.
    fn norm_velocity(&self, m: &HillMuscle, u: f64, x: f64) -> f64 {
        -u * self.cos_pennation(m, x) / m.v_max
    }

    /// `f_V(ṽ)` at shortening rate `u` along the line (Thelen: at full activation).
    pub fn force_velocity(&self, m: &HillMuscle, u: f64, x: f64) -> f64 {
        self.curves().force_velocity(self.norm_velocity(m, u, x))
    }

    /// The shortening rate along the line at which `f_V = g`: `u = −V_max f_V⁻¹(g)/cos α`.
    pub fn force_velocity_inverse(&self, m: &HillMuscle, g: f64, x: f64) -> f64 {
        -self.curves().force_velocity_inverse(g) * m.v_max / self.cos_pennation(m, x)
    }

    /// `V_max / cos α`, where `ṽ = −1` and `f_V = 0` in all three families.
    pub fn max_shortening_rate(&self, m: &HillMuscle, x: f64) -> f64 {
        m.v_max / self.cos_pennation(m, x)
    }

    /// The activation the fibre needs for tendon force `phi` at `x` while shortening at `u`.
    pub fn activation(&self, m: &HillMuscle, phi: f64, x: f64, u: f64) -> f64 {
        let (l, cos) = self.fibre(m, x);
        let c = self.curves();
        let f_l = c.active_force_length(l);
        let z = (phi / cos - m.f_max * c.passive_force_length(l)) / (m.f_max * f_l);
        c.activation(z, -u * cos / m.v_max, f_l)
    }

    /// The tendon force (N) the fibre produces at activation `a`, contractile length `x` and
    /// shortening rate `u`: `F_max (a f_L f_V(ṽ) + f_PE + β ṽ) cos α`, the force balance that
    /// [`OpenSimCurves::activation`] inverts.
    pub fn force_at_activation(&self, m: &HillMuscle, a: f64, x: f64, u: f64) -> f64 {
        let (l, cos) = self.fibre(m, x);
        let c = self.curves();
        let v = -u * cos / m.v_max;
        m.f_max
            * (c.active_factor(a, v) * c.active_force_length(l) + c.passive_force_length(l) + c.fiber_damping() * v)
            * cos
    }

    /// The shortening rate along the line at which [`OpenSimCurves::activation`] equals `a`.
    pub fn rate_at_activation(&self, m: &HillMuscle, phi: f64, x: f64, a: f64) -> f64 {
        let (f_l, cos, f_pe) = self.fibre_forces(m, x);
        let z = (phi / cos - f_pe) / (m.f_max * f_l);
        self.rate_at_activation_from(m, z, f_l, cos, a)
    }

    /// [`OpenSimCurves::rate_at_activation`] from the normalised active force `z`, `f_L` and
    /// `cos α` of the state: `u = −V_max ṽ(z, a, f_L)/cos α`.
    pub(crate) fn rate_at_activation_from(&self, m: &HillMuscle, z: f64, f_l: f64, cos: f64, a: f64) -> f64 {
        -self.curves().velocity_at_activation(z, a, f_l) * m.v_max / cos
    }

    /// `(f_L(l̃), cos α, F_PE(l̃) (N))` at contractile length `x` (m), from one `(l̃, cos α)`.
    pub(crate) fn fibre_forces(&self, m: &HillMuscle, x: f64) -> (f64, f64, f64) {
        let (l, cos) = self.fibre(m, x);
        let c = self.curves();
        (c.active_force_length(l), cos, m.f_max * c.passive_force_length(l))
    }
}
