//! Thelen 2003: exponential/linear tendon, Gaussian active and exponential passive fibre
//! force–length curves, and a Hill/Katz force–velocity relation whose speed scales with
//! activation — exactly as OpenSim 4.6's `Thelen2003Muscle` implements them.
//!
//! Thelen, D.G. *Adjustment of muscle mechanics model parameters to simulate dynamic
//! contractions in older adults.* J. Biomech. Eng. 125:70–77 (2003).
//!
//! Notation: `ε` tendon strain, `l̃` normalised fibre length, `ṽ` normalised fibre velocity
//! (positive lengthening), `f_V` the force–velocity multiplier (see [`super`]).
//!
//! ## Tendon (Thelen Eq. 3; OpenSim `Thelen2003Muscle::calcfse`)
//! With `ε₀` = [`Thelen2003::fmax_tendon_strain`], `k_toe = 3`, `F_toe = 0.33` and OpenSim's
//! exact toe strain `ε_toe = 99 ε₀ e³/(166 e³ − 67)` and linear stiffness
//! `k_lin = 0.67/(ε₀ − ε_toe)` (so that `f̃_T(ε₀) = 1` and the curve is C¹):
//! * `f̃_T = 0` for `ε ≤ 0`,
//! * `f̃_T = F_toe (e^{k_toe ε/ε_toe} − 1)/(e^{k_toe} − 1)` for `0 < ε ≤ ε_toe`,
//! * `f̃_T = k_lin (ε − ε_toe) + F_toe` for `ε > ε_toe`.
//!
//! ## Fibre force–length (Thelen Eqs. 4–5; `calcfal`, `calcfpe`)
//! * active: `f_L = exp(−(l̃ − 1)²/γ)`, `γ` = [`Thelen2003::kshape_active`];
//! * passive: `f_PE = (e^{k_PE (l̃ − 1)/ε₀ᴹ} − 1)/(e^{k_PE} − 1)` for `l̃ > 1`, else 0, with
//!   `k_PE` = [`Thelen2003::kshape_passive`] and `ε₀ᴹ` = [`Thelen2003::fmax_muscle_strain`].
//!
//! ## Force–velocity (Thelen Eqs. 6–7; `calcdlceN`)
//! OpenSim computes the fibre velocity from the force multiplier, and the speed scales with
//! activation through `s(a) = 0.25 + 0.75 a` (activation clamped to
//! `[minimum_activation, 1]` as `Thelen2003Muscle` does). With `A_f` = [`Thelen2003::af`],
//! `F_len` = [`Thelen2003::flen`], `K = 2 + 2/A_f` and `θ` = the extrapolation threshold:
//! * concentric, `0 < f_V ≤ 1`: `ṽ = s (f_V − 1)/(1 + f_V/A_f)`;
//! * eccentric, `1 < f_V < θ F_len`: `ṽ = s (f_V − 1)(F_len − 1)/(K (F_len − f_V))`;
//! * outside `(0, θ F_len)` both branches continue linearly (value and slope matched at
//!   `f_V = 0` and at `f_V = θ F_len`), so the relation is defined and strictly increasing for
//!   every `f_V`.
//!
//! [`Thelen2003::force_velocity_inverse_at`] is that relation (`ṽ` from `f_V`);
//! [`Thelen2003::force_velocity_at`] is its exact closed-form inverse (`f_V` from `ṽ`). The
//! slope `df_V/dṽ` at `ṽ = 0` is `(1 + 1/A_f)/s` from the shortening side and twice that from
//! the lengthening side (Thelen's `K = 2 + 2/A_f`): the curve is continuous but not C¹ there.
//! The methods without `_at` use full activation (`s = 1`).

use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Toe-region exponential shape `k_toe` (Thelen 2003 Eq. 3; `Thelen2003Muscle::calcfse`).
pub const K_TOE: f64 = 3.0;
/// Normalised tendon force at the end of the toe region `F_toe` (Thelen 2003 Eq. 3).
pub const F_TOE: f64 = 0.33;

/// `e^{k_toe}` (`k_toe` = [`K_TOE`] = 3), correctly rounded: the toe-strain formula's
/// `e³`, a constant the curves would otherwise recompute at every evaluation
/// (`K_TOE.exp()` gives these bits; tests/suite/muscle_curves.rs).
pub const EXP_K_TOE: f64 = 20.085536923187668;
/// `e^{k_toe} − 1`, correctly rounded: the toe region's normaliser (`K_TOE.exp_m1()`).
pub const EXPM1_K_TOE: f64 = 19.085536923187668;

/// Activation-independent part of the maximum-velocity scale `s(a) = 0.25 + 0.75 a`
/// (Thelen 2003 Eq. 6; `Thelen2003Muscle::calcdlceN`).
pub const VELOCITY_SCALE_BASE: f64 = 0.25;
/// Activation-dependent part of the maximum-velocity scale (Thelen 2003 Eq. 6).
pub const VELOCITY_SCALE_ACTIVATION: f64 = 0.75;

/// Bisection steps for [`Thelen2003::activation_for`] (an interval inside [0, 1] reaches
/// machine precision in < 60).
const ACTIVATION_ITER: usize = 100;

/// Parameters of the Thelen 2003 curves; `Default` is OpenSim 4.6's `Thelen2003Muscle`
/// (`constructProperties`). Field aliases accept OpenSim's property names.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thelen2003 {
    /// Tendon strain at `F_max`, `ε₀` (dimensionless; OpenSim `FmaxTendonStrain`, default 0.04).
    #[serde(alias = "FmaxTendonStrain")]
    pub fmax_tendon_strain: f64,
    /// Passive fibre strain at `F_max`, `ε₀ᴹ` (dimensionless; OpenSim `FmaxMuscleStrain`,
    /// default 0.6).
    #[serde(alias = "FmaxMuscleStrain")]
    pub fmax_muscle_strain: f64,
    /// Width `γ` of the Gaussian active force–length curve (dimensionless, in `l̃²`;
    /// OpenSim `KshapeActive`, default 0.45).
    #[serde(alias = "KshapeActive")]
    pub kshape_active: f64,
    /// Exponential shape `k_PE` of the passive fibre curve (dimensionless; OpenSim
    /// `KshapePassive`, default 5.0 in OpenSim 4.6; Thelen's paper uses 4 for young adults).
    #[serde(alias = "KshapePassive")]
    pub kshape_passive: f64,
    /// Force–velocity shape `A_f` (dimensionless; OpenSim `Af`, default 0.25).
    #[serde(alias = "Af")]
    pub af: f64,
    /// Eccentric force asymptote `F_len` (multiple of the isometric force; OpenSim `Flen`,
    /// default 1.4 in OpenSim 4.6).
    #[serde(alias = "Flen")]
    pub flen: f64,
    /// Fraction `θ` of `F_len` beyond which the eccentric branch continues linearly
    /// (dimensionless, in (1/F_len, 1); OpenSim `fv_linear_extrap_threshold`, default 0.95).
    pub fv_linear_extrap_threshold: f64,
    /// Lowest activation (dimensionless, in (0, 1); OpenSim `minimum_activation`, default 0.01);
    /// the force–velocity relation clamps activation to `[minimum_activation, 1]`.
    pub minimum_activation: f64,
}

impl Default for Thelen2003 {
    fn default() -> Self {
        Thelen2003 {
            fmax_tendon_strain: 0.04,
            fmax_muscle_strain: 0.6,
            kshape_active: 0.45,
            kshape_passive: 5.0,
            af: 0.25,
            flen: 1.4,
            fv_linear_extrap_threshold: 0.95,
            minimum_activation: 0.01,
        }
    }
}

/// `(field, reason)` when `value` is not finite or fails `ok`.
fn check(field: &str, value: f64, ok: bool, reason: &str) -> Result<(), FieldError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("{reason} (got {value})")))
    }
}

impl Thelen2003 {
    /// Checks every parameter against the ranges OpenSim's setters accept
    /// (`Thelen2003Muscle::setFmaxTendonStrain` etc.); `Err(FieldError::new(field, reason))` names the first
    /// bad one.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("fmax_tendon_strain", self.fmax_tendon_strain, self.fmax_tendon_strain > 0.0, "must be > 0")?;
        check("fmax_muscle_strain", self.fmax_muscle_strain, self.fmax_muscle_strain > 0.0, "must be > 0")?;
        check("kshape_active", self.kshape_active, self.kshape_active > 0.0, "must be > 0")?;
        check("kshape_passive", self.kshape_passive, self.kshape_passive > 0.0, "must be > 0")?;
        check("af", self.af, self.af > 0.0, "must be > 0")?;
        check("flen", self.flen, self.flen > 1.0, "must be > 1")?;
        let t = self.fv_linear_extrap_threshold;
        check("fv_linear_extrap_threshold", t, t > 1.0 / self.flen && t < 1.0, "must be in (1/flen, 1)")?;
        let m = self.minimum_activation;
        check("minimum_activation", m, m > 0.0 && m < 1.0, "must be in (0, 1)")
    }

    /// OpenSim's exact toe strain `ε_toe = 99 ε₀ e³/(166 e³ − 67)` and linear stiffness
    /// `k_lin = 0.67/(ε₀ − ε_toe)`.
    fn toe(&self) -> (f64, f64) {
        let e0 = self.fmax_tendon_strain;
        let e3 = EXP_K_TOE;
        let e_toe = 99.0 * e0 * e3 / (166.0 * e3 - 67.0);
        (e_toe, (1.0 - F_TOE) / (e0 - e_toe))
    }

    /// Normalised tendon force `f̃_T(ε)`.
    pub fn tendon_force(&self, strain: f64) -> f64 {
        let (e_toe, k_lin) = self.toe();
        if strain > e_toe {
            k_lin * (strain - e_toe) + F_TOE
        } else if strain > 0.0 {
            F_TOE / EXPM1_K_TOE * (K_TOE * strain / e_toe).exp_m1()
        } else {
            0.0
        }
    }

    /// Tendon stiffness `df̃_T/dε`.
    pub fn tendon_force_slope(&self, strain: f64) -> f64 {
        let (e_toe, k_lin) = self.toe();
        if strain > e_toe {
            k_lin
        } else if strain > 0.0 {
            F_TOE / EXPM1_K_TOE * (K_TOE / e_toe) * (K_TOE * strain / e_toe).exp()
        } else {
            0.0
        }
    }

    /// Inverse of [`Self::tendon_force`] in closed form: the strain `ε ≥ 0` at which the
    /// normalised tendon force is `force`; `0` (slack) for `force ≤ 0`.
    pub fn tendon_strain(&self, force: f64) -> f64 {
        let (e_toe, k_lin) = self.toe();
        if force > F_TOE {
            e_toe + (force - F_TOE) / k_lin
        } else if force > 0.0 {
            e_toe / K_TOE * (force * EXPM1_K_TOE / F_TOE).ln_1p()
        } else {
            0.0
        }
    }

    /// Active force–length multiplier `f_L(l̃) = exp(−(l̃ − 1)²/γ)`.
    pub fn active_force_length(&self, l: f64) -> f64 {
        let d = l - 1.0;
        (-d * d / self.kshape_active).exp()
    }

    /// `df_L/dl̃`.
    pub fn active_force_length_slope(&self, l: f64) -> f64 {
        -2.0 * (l - 1.0) / self.kshape_active * self.active_force_length(l)
    }

    /// Passive fibre force `f_PE(l̃)` (zero for `l̃ ≤ 1`).
    pub fn passive_force_length(&self, l: f64) -> f64 {
        if l > 1.0 {
            let k = self.kshape_passive;
            (k * (l - 1.0) / self.fmax_muscle_strain).exp_m1() / k.exp_m1()
        } else {
            0.0
        }
    }

    /// `df_PE/dl̃`.
    pub fn passive_force_length_slope(&self, l: f64) -> f64 {
        if l > 1.0 {
            let (k, e0) = (self.kshape_passive, self.fmax_muscle_strain);
            k / e0 * (k * (l - 1.0) / e0).exp() / k.exp_m1()
        } else {
            0.0
        }
    }

    /// The maximum-velocity scale `s(a) = 0.25 + 0.75 a`, with `a` clamped to
    /// `[minimum_activation, 1]`.
    pub(crate) fn velocity_scale(&self, activation: f64) -> f64 {
        let a = activation.max(self.minimum_activation).min(1.0);
        VELOCITY_SCALE_BASE + VELOCITY_SCALE_ACTIVATION * a
    }

    /// `K = 2 + 2/A_f`, the eccentric branch's factor.
    fn k_ecc(&self) -> f64 {
        2.0 + 2.0 / self.af
    }

    /// The eccentric extrapolation point: `(f_V0, h0, m)` with `f_V0 = θ F_len`, `h0` the
    /// velocity per unit scale there and `m = dh/df_V` there.
    fn ecc_joint(&self) -> (f64, f64, f64) {
        let (fl, k) = (self.flen, self.k_ecc());
        let fv0 = self.fv_linear_extrap_threshold * fl;
        let gap = fl - fv0;
        (fv0, (fv0 - 1.0) * (fl - 1.0) / (k * gap), (fl - 1.0) * (fl - 1.0) / (k * gap * gap))
    }

    /// Velocity per unit scale, `h(f_V) = ṽ/s` (see the module docs).
    fn h(&self, fv: f64) -> f64 {
        let (fv0, h0, m) = self.ecc_joint();
        if fv <= 0.0 {
            -1.0 + (1.0 + 1.0 / self.af) * fv
        } else if fv <= 1.0 {
            (fv - 1.0) / (1.0 + fv / self.af)
        } else if fv < fv0 {
            (fv - 1.0) * (self.flen - 1.0) / (self.k_ecc() * (self.flen - fv))
        } else {
            h0 + m * (fv - fv0)
        }
    }

    /// `(f_V, df_V/dw)` at velocity per unit scale `w = ṽ/s`.
    fn fv_of_w(&self, w: f64) -> (f64, f64) {
        let (fv0, h0, m) = self.ecc_joint();
        let c = 1.0 + 1.0 / self.af;
        if w <= -1.0 {
            ((w + 1.0) / c, 1.0 / c)
        } else if w <= 0.0 {
            let d = 1.0 - w / self.af;
            ((1.0 + w) / d, c / (d * d))
        } else if w < h0 {
            let (a, k) = (self.flen - 1.0, self.k_ecc());
            let d = a + w * k;
            ((a + w * k * self.flen) / d, k * a * a / (d * d))
        } else {
            (fv0 + (w - h0) / m, 1.0 / m)
        }
    }

    /// The normalised fibre velocity `ṽ` at which the force–velocity multiplier is `fv`, at
    /// activation `activation`: OpenSim's `Thelen2003Muscle::calcdlceN` divided by the
    /// activation-independent factors. Defined and strictly increasing for every `fv`.
    pub fn force_velocity_inverse_at(&self, fv: f64, activation: f64) -> f64 {
        self.velocity_scale(activation) * self.h(fv)
    }

    /// The force–velocity multiplier `f_V` at normalised fibre velocity `v`, at activation
    /// `activation`: the exact inverse of [`Self::force_velocity_inverse_at`].
    pub fn force_velocity_at(&self, v: f64, activation: f64) -> f64 {
        self.fv_of_w(v / self.velocity_scale(activation)).0
    }

    /// `df_V/dṽ` at `v`, at activation `activation` (the left-hand slope at `ṽ = 0`).
    pub fn force_velocity_slope_at(&self, v: f64, activation: f64) -> f64 {
        let s = self.velocity_scale(activation);
        self.fv_of_w(v / s).1 / s
    }

    /// [`Self::force_velocity_at`] at full activation.
    pub fn force_velocity(&self, v: f64) -> f64 {
        self.force_velocity_at(v, 1.0)
    }

    /// [`Self::force_velocity_slope_at`] at full activation.
    pub fn force_velocity_slope(&self, v: f64) -> f64 {
        self.force_velocity_slope_at(v, 1.0)
    }

    /// `(f_V(ṽ), df_V/dṽ)`.
    pub fn force_velocity_value_slope(&self, v: f64) -> (f64, f64) {
        (self.force_velocity(v), self.force_velocity_slope(v))
    }

    /// [`Self::force_velocity_inverse_at`] at full activation.
    pub fn force_velocity_inverse(&self, fv: f64) -> f64 {
        self.force_velocity_inverse_at(fv, 1.0)
    }

    /// The activation `a` at which the fibre carries normalised active demand `z` at normalised
    /// velocity `v`: the root of `a f_V(v; a) = z` (`z = F_active/(F_max f_L)`), by bisection to
    /// machine precision when `[minimum_activation, 1]` brackets it. Where `f_V > 0`,
    /// `a f_V(v; a)` increases with `a` (Thelen's curve is concave in `ṽ/s` there), so the root
    /// is unique. Below `minimum_activation` and above 1 the velocity scale is clamped, so
    /// there `a = z/f_V(v; a_end)`; that value is returned when it lies beyond the end (and
    /// `z/f_V(v; 1)` when nothing brackets a root).
    pub(crate) fn activation_for(&self, z: f64, v: f64) -> f64 {
        let (a_lo, a_hi) = (self.minimum_activation, 1.0);
        let g = |a: f64| a * self.force_velocity_at(v, a) - z;
        let (g_lo, g_hi) = (g(a_lo), g(a_hi));
        if g_lo == 0.0 {
            return a_lo;
        }
        if g_hi == 0.0 {
            return a_hi;
        }
        if (g_lo < 0.0) == (g_hi < 0.0) {
            let above = z / self.force_velocity_at(v, a_hi);
            let below = z / self.force_velocity_at(v, a_lo);
            return if above <= a_hi && below < a_lo { below } else { above };
        }
        let (mut lo, mut hi) = (a_lo, a_hi);
        for _ in 0..ACTIVATION_ITER {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if (g(mid) < 0.0) == (g_lo < 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Lowest activation (OpenSim `minimum_activation`).
    pub fn minimum_activation(&self) -> f64 {
        self.minimum_activation
    }

    /// The eccentric force asymptote `F_len`. OpenSim's linear continuation beyond
    /// `θ F_len` lets `f_V` exceed it at very fast lengthening; `F_len` is the curve's own
    /// ceiling.
    pub fn max_eccentric_multiplier(&self) -> f64 {
        self.flen
    }

    /// Fibre damping (none in `Thelen2003Muscle`): always 0.
    pub fn fiber_damping(&self) -> f64 {
        0.0
    }
}
