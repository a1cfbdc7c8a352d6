//! Schutte 1993: the tendon, active and passive fibre force–length relations as splines given
//! with each muscle, and a damped Hill force–velocity relation — as OpenSim 4.6's
//! `Schutte1993Muscle_Deprecated` computes them (`computeActuation`, `calcTendonForce`,
//! `calcNonzeroPassiveForce`, `calcFiberVelocity`). OpenSim's wrist model (Gonzalez, Buchanan
//! & Delp 1997) is built of these muscles.
//!
//! Schutte, L.M. *Using musculoskeletal models to explore strategies for improving performance
//! in electrical stimulation-induced leg cycle ergometry.* PhD thesis, Stanford University
//! (1992); Schutte, Rodgers, Zajac & Glaser, IEEE Trans. Rehab. Eng. 1:109–125 (1993).
//!
//! Notation as in [`super`]: `ε` tendon strain, `l̃` normalised fibre length, `ṽ` normalised
//! fibre velocity (positive lengthening). Schutte normalises time by `time_scale` `τ_s`, so
//! `ṽ = v_M τ_s / L_opt`: the muscle's `V_max` is `L_opt/τ_s` and `ṽ = −1` is the fastest
//! shortening.
//!
//! * **Tendon:** `f̃_T(ε)` = the `tendon_force_length_curve` spline at `ε = (L_T − L_slack)/L_slack`,
//!   0 for `ε < 0`.
//! * **Active force–length:** `f_L(l̃)` = the `active_force_length_curve` spline, clamped at 0.
//! * **Passive force–length:** `f_PE(l̃)` = the `passive_force_length_curve` spline when the
//!   muscle gives one, else OpenSim's exponential `e^{8(l̃ − 1)}/e⁴` (1 at `l̃ = 1.5`).
//! * **Force–velocity with damping `d`:** OpenSim solves for the velocity from the fibre force
//!   `F_vd = f̃_T/cos α − f_PE` by a quadratic in `ṽ` (`calcFiberVelocity`, with
//!   `k_v = 0.15`, `k_s = 0.13`, `F_ecc = 1.4`). Both of its branches are the relation
//!   `F_vd = a f_L f_V(ṽ) + d ṽ` with
//!   * `f_V(ṽ) = k_v (1 + ṽ)/(k_v − ṽ)` for `−1 < ṽ < 0` (Hill's hyperbola, `f_V(−1) = 0`),
//!   * `f_V(ṽ) = (F_ecc ṽ + s)/(ṽ + s)` for `ṽ ≥ 0`, `s = k_s k_v/(k_v + 1)` (rising from 1
//!     to `F_ecc`),
//!   * `f_V = 0` for `ṽ ≤ −1`;
//!
//!   so the family is the contract's damped force balance with fibre damping `β = d`
//!   ([`crate::model::muscle::opensim`]).
//!
//! The activation dynamics (`activation1`, `activation2`) are kept for the record; sinew's
//! resolvers set the contractile rate, not the excitation.

use crate::error::FieldError;
use crate::model::function::{CoordinateFunction, FunctionSpec};
use serde::{Deserialize, Serialize};

/// Hill's shape constant `k_v` of the concentric branch (`calcFiberVelocity`'s `kv`).
pub const KV: f64 = 0.15;
/// Slope constant `k_s` of the eccentric branch (`calcFiberVelocity`'s `slope_k`).
pub const SLOPE_K: f64 = 0.13;
/// Eccentric force asymptote `F_ecc` (`calcFiberVelocity`'s `fmax`).
pub const ECCENTRIC_FORCE_MAX: f64 = 1.4;
/// Exponent of OpenSim's default passive curve `e^{8(l̃ − 1)}/e⁴` (`calcNonzeroPassiveForce`).
pub const DEFAULT_PASSIVE_EXPONENT: f64 = 8.0;
/// Bracketed Newton steps inverting the tendon spline (each segment is a cubic).
const INVERSE_ITER: usize = 100;

/// The eccentric branch's `s = k_s k_v/(k_v + 1)`.
fn eccentric_s() -> f64 {
    SLOPE_K * KV / (KV + 1.0)
}

/// Knots of one of the muscle's curves (OpenSim `SimmSpline`: `x` strictly increasing, at
/// least two knots).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Knots {
    /// Abscissae (`ε` for the tendon, `l̃` for the fibre curves).
    pub x: Vec<f64>,
    /// Values (normalised force).
    pub y: Vec<f64>,
}

/// Parameters of a Schutte 1993 muscle; `Default` is OpenSim 4.6's
/// `Schutte1993Muscle_Deprecated::constructProperties` (its passive curve left out: OpenSim
/// then uses the exponential, see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schutte1993Params {
    /// Time normalisation `τ_s` (s; OpenSim `time_scale`, default 0.1): `V_max = L_opt/τ_s`.
    pub time_scale: f64,
    /// Activation rate constant of rising excitation (1; OpenSim `activation1`, default 7.667).
    pub activation1: f64,
    /// Activation rate constant of rising and falling excitation (1; OpenSim `activation2`,
    /// default 1.459854).
    pub activation2: f64,
    /// Fibre damping `d` (normalised force per normalised velocity; OpenSim `damping`,
    /// default 0.1).
    pub damping: f64,
    /// `f̃_T(ε)`.
    pub tendon_force_length_curve: Knots,
    /// `f_L(l̃)` before the clamp at 0.
    pub active_force_length_curve: Knots,
    /// `f_PE(l̃)`; `None`: OpenSim's exponential.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub passive_force_length_curve: Option<Knots>,
}

impl Default for Schutte1993Params {
    fn default() -> Self {
        // OpenSim 4.6, Schutte1993Muscle_Deprecated::constructProperties.
        Schutte1993Params {
            time_scale: 0.1,
            activation1: 7.667,
            activation2: 1.459854,
            damping: 0.1,
            tendon_force_length_curve: Knots {
                x: vec![
                    -10.0, -0.002, -0.001, 0.0, 0.00131, 0.00281, 0.00431, 0.00581, 0.00731, 0.00881, 0.0103, 0.0118,
                    0.0123, 9.2, 9.201, 9.202, 20.0,
                ],
                y: vec![
                    0.0, 0.0, 0.0, 0.0, 0.0108, 0.0257, 0.0435, 0.0652, 0.0915, 0.123, 0.161, 0.208, 0.227, 345.0,
                    345.0, 345.0, 345.0,
                ],
            },
            active_force_length_curve: Knots {
                x: vec![
                    -5.307692, -4.307692, -1.923077, -0.884615, -0.269231, 0.230769, 0.461538, 0.52725, 0.62875,
                    0.71875, 0.86125, 1.045, 1.2175, 1.43875, 1.5, 1.615385, 2.0, 2.961538, 3.692308, 5.461538,
                    9.901902,
                ],
                y: vec![
                    0.012188, 0.021899, 0.036466, 0.052493, 0.075312, 0.114158, 0.157859, 0.226667, 0.636667, 0.856667,
                    0.95, 0.993333, 0.77, 0.246667, 0.193821, 0.133252, 0.072683, 0.044417, 0.036341, 0.021899,
                    0.007332,
                ],
            },
            passive_force_length_curve: None,
        }
    }
}

impl Schutte1993Params {
    /// Whether these are OpenSim's defaults.
    pub(crate) fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The activation time constants at full excitation and at rest (s):
    /// `τ_s/(activation1 + activation2)` and `τ_s/activation2`, from
    /// `ȧ = (e − a)(activation1 e + activation2)/τ_s` (rising) and `(e − a) activation2/τ_s`
    /// (falling).
    pub fn activation_time_constants_s(&self) -> (f64, f64) {
        (self.time_scale / (self.activation1 + self.activation2), self.time_scale / self.activation2)
    }

    /// Positive finite `time_scale`, finite non-negative `damping` and activation constants,
    /// valid knots; `Err(FieldError)` names the first bad field.
    pub fn validate(&self) -> Result<(), FieldError> {
        Schutte1993::new(self).map(|_| ())
    }

    /// The constants' checks of [`Schutte1993Params::validate`].
    fn check_constants(&self) -> Result<(), FieldError> {
        for (field, v, ok, bound) in [
            ("time_scale", self.time_scale, self.time_scale > 0.0, "> 0"),
            ("activation1", self.activation1, self.activation1 >= 0.0, "≥ 0"),
            ("activation2", self.activation2, self.activation2 > 0.0, "> 0"),
            ("damping", self.damping, self.damping >= 0.0, "≥ 0"),
        ] {
            if !(v.is_finite() && ok) {
                return Err(FieldError::new(field, format!("must be a finite number {bound}, got {v}")));
            }
        }
        Ok(())
    }
}

/// The `SimmSpline` through `k`; the error names `field` (the knots' checks).
fn spline(field: &str, k: &Knots) -> Result<CoordinateFunction, FieldError> {
    CoordinateFunction::from_spec(&FunctionSpec::SimmSpline { x: k.x.clone(), y: k.y.clone() })
        .map_err(|why| FieldError::new(field, why))
}

/// The curves of one Schutte 1993 muscle, ready to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct Schutte1993 {
    /// The parameters the curves were built from.
    pub params: Schutte1993Params,
    tendon: CoordinateFunction,
    active: CoordinateFunction,
    passive: Option<CoordinateFunction>,
}

impl Serialize for Schutte1993 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.params.serialize(s)
    }
}

impl Schutte1993 {
    /// The curves of `p`; the error names the first bad constant or curve.
    pub fn new(p: &Schutte1993Params) -> Result<Self, FieldError> {
        p.check_constants()?;
        Ok(Schutte1993 {
            params: p.clone(),
            tendon: spline("tendon_force_length_curve", &p.tendon_force_length_curve)?,
            active: spline("active_force_length_curve", &p.active_force_length_curve)?,
            passive: p
                .passive_force_length_curve
                .as_ref()
                .map(|k| spline("passive_force_length_curve", k))
                .transpose()?,
        })
    }

    /// `f̃_T(ε)`: the spline, 0 for `ε < 0` (`calcTendonForce`).
    pub fn tendon_force(&self, strain: f64) -> f64 {
        if strain < 0.0 {
            0.0
        } else {
            self.tendon.value(strain)
        }
    }

    /// `df̃_T/dε` (0 for `ε < 0`).
    pub fn tendon_force_slope(&self, strain: f64) -> f64 {
        if strain < 0.0 {
            0.0
        } else {
            self.tendon.derivs(strain)[1]
        }
    }

    /// The smallest `ε ≥ 0` with `f̃_T(ε) = force` (0 for `force ≤ 0`; the spline's linear
    /// continuation beyond its last knot): the first knot interval whose end value (the spline
    /// passes through its knots) reaches `force`, then Newton's method kept inside it.
    pub fn tendon_strain(&self, force: f64) -> f64 {
        if force.is_nan() {
            return f64::NAN;
        }
        if force <= 0.0 {
            return 0.0;
        }
        let k = &self.params.tendon_force_length_curve;
        let mut lo = 0.0;
        let mut hi = None;
        for (&x, &y) in k.x.iter().zip(&k.y).filter(|(&x, _)| x > 0.0) {
            if y >= force {
                hi = Some(x);
                break;
            }
            lo = x;
        }
        let Some(mut hi) = hi else {
            // Beyond the last knot the spline continues linearly.
            let end = *k.x.last().expect("validated knots");
            let slope = self.tendon.derivs(end)[1];
            return if slope > 0.0 { end + (force - self.tendon.value(end)) / slope } else { f64::INFINITY };
        };
        let mut e = 0.5 * (lo + hi);
        for _ in 0..INVERSE_ITER {
            let [f, df, _, _] = self.tendon.derivs(e);
            let g = f - force;
            if g == 0.0 {
                return e;
            }
            if g < 0.0 {
                lo = e;
            } else {
                hi = e;
            }
            let mut next = if df > 0.0 { e - g / df } else { f64::NAN };
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            let step = (next - e).abs();
            e = next;
            if step <= 4.0 * f64::EPSILON * e.abs().max(1e-3) || hi - lo <= 4.0 * f64::EPSILON * hi.abs() {
                break;
            }
        }
        e
    }

    /// `f_L(l̃)`: the spline clamped at 0 (as `computeActuation` clamps it).
    pub fn active_force_length(&self, l: f64) -> f64 {
        self.active.value(l).max(0.0)
    }

    /// `f_PE(l̃)`: the muscle's spline, or `e^{8(l̃ − 1)}/e⁴` (`calcNonzeroPassiveForce` at zero
    /// velocity).
    pub fn passive_force_length(&self, l: f64) -> f64 {
        match &self.passive {
            Some(p) => p.value(l),
            None => (DEFAULT_PASSIVE_EXPONENT * (l - 1.0)).exp() / (0.5 * DEFAULT_PASSIVE_EXPONENT).exp(),
        }
    }

    /// `(f_V(ṽ), df_V/dṽ)` (see the module docs).
    pub fn force_velocity_value_slope(&self, v: f64) -> (f64, f64) {
        if v <= -1.0 {
            (0.0, 0.0)
        } else if v < 0.0 {
            let den = KV - v;
            (KV * (1.0 + v) / den, KV * (KV + 1.0) / (den * den))
        } else {
            let s = eccentric_s();
            let den = v + s;
            ((ECCENTRIC_FORCE_MAX * v + s) / den, s * (ECCENTRIC_FORCE_MAX - 1.0) / (den * den))
        }
    }

    /// `f_V(ṽ)`.
    pub fn force_velocity(&self, v: f64) -> f64 {
        self.force_velocity_value_slope(v).0
    }

    /// `f_V⁻¹`: `−1` for `f_V ≤ 0`, `k_v (f_V − 1)/(k_v + f_V)` below 1, `s (1 − f_V)/(f_V − F_ecc)`
    /// above, `+∞` from `F_ecc` on.
    pub fn force_velocity_inverse(&self, fv: f64) -> f64 {
        if fv.is_nan() {
            f64::NAN
        } else if fv <= 0.0 {
            -1.0
        } else if fv < 1.0 {
            KV * (fv - 1.0) / (KV + fv)
        } else if fv < ECCENTRIC_FORCE_MAX {
            eccentric_s() * (1.0 - fv) / (fv - ECCENTRIC_FORCE_MAX)
        } else {
            f64::INFINITY
        }
    }

    /// The normalised velocity at which `a f_L f_V(ṽ) + d ṽ = f_vd` (`f_vd`: the fibre force
    /// less the passive one, per `F_max`), at activation `a > 0` and active factor `f_l`: the
    /// root of OpenSim's `calcFiberVelocity` on each branch (`ṽ² + b ṽ + c = 0`), taken in the
    /// form without cancellation; `f_V⁻¹(f_vd/(a f_L))` without damping.
    pub(crate) fn damped_velocity(&self, a: f64, f_l: f64, f_vd: f64) -> f64 {
        let d = self.params.damping;
        let active = a * f_l;
        if d == 0.0 || active.is_nan() || active <= 0.0 {
            return self.force_velocity_inverse(f_vd / active);
        }
        if f_vd < -d {
            // Beyond the fastest shortening f_V = 0: damping alone.
            return f_vd / d;
        }
        let (b, c, sign) = if f_vd < active {
            (-(f_vd + KV * active + KV * d) / d, KV * (f_vd - active) / d, -1.0)
        } else {
            let s = eccentric_s();
            (-(f_vd - ECCENTRIC_FORCE_MAX * active) / d + s, -s * (f_vd - active) / d, 1.0)
        };
        let root = (b * b - 4.0 * c).max(0.0).sqrt();
        // The root (−b + sign·√D)/2, or c over the other root where the sum would cancel.
        if sign * -b >= 0.0 {
            0.5 * (-b + sign * root)
        } else {
            2.0 * c / (-b - sign * root)
        }
    }

    /// No activation floor: the class has none (its controls' `min_control` bounds the
    /// excitation).
    pub fn minimum_activation(&self) -> f64 {
        0.0
    }

    /// `F_ecc`.
    pub fn max_eccentric_multiplier(&self) -> f64 {
        ECCENTRIC_FORCE_MAX
    }

    /// `d`.
    pub fn fiber_damping(&self) -> f64 {
        self.params.damping
    }
}
