//! Millard 2012: curves made of quintic Bézier corners (`bezier`), built from a few
//! physiological parameters exactly as OpenSim 4.6's `SmoothSegmentedFunctionFactory` builds
//! them for `Millard2012EquilibriumMuscle`.
//!
//! Millard, M., Uchida, T., Seth, A., Delp, S.L. *Flexing computational muscle: modeling
//! and simulation of musculotendon dynamics.* J. Biomech. Eng. 135:021005 (2013).
//!
//! [`Millard2012Params`] holds the parameters (OpenSim's property names, grouped by
//! OpenSim's curve classes); [`Millard2012`] holds the control points built from them once,
//! and evaluates. With `c = 0.1 + 0.8 curviness` and `corner(P₀, s₀, P₁, s₁)` the corner
//! segment of `bezier::QuinticBezier::corner`:
//!
//! ## Tendon (`TendonForceLengthCurve`, `createTendonForceLengthCurve`)
//! In `x = 1 + ε`: linear of slope `k_iso` through `(1 + ε₀, 1)` above the toe end
//! `y_toe = f_toe`, `x_toe = 1 + ε₀ + (f_toe − 1)/k_iso`; below it two corners from `(1, 0)`
//! (slope 0) through a control point on the line from the foot `x_foot = 1 + (x_toe − 1)/10`
//! to the corner at half the toe force, to `(x_toe, f_toe)` (slope `k_iso`). Curviness 0.5
//! for the defaults `k_iso = 1.375/ε₀`, `f_toe = 2/3` when those are left unset.
//!
//! ## Passive fibre (`FiberForceLengthCurve`, `createFiberForceLengthCurve`)
//! Two corners from `(1 + e₀, 0)` (slope 0) to `(x_low, y_low)` (slope `k_low`) to
//! `(1 + e₁, 1)` (slope `k_iso`), with `Δx = min(0.1/k_iso, 0.1 (e₁ − e₀))`,
//! `x_low = 1 + e₀ + Δx`, `y_low = k_low Δx/2`; linear beyond `1 + e₁`. Defaults when unset:
//! `k_iso = 2/(e₁ − e₀)`, `k_low = 0.2`, curviness 0.75.
//!
//! ## Active force–length (`ActiveForceLengthCurve`, `createFiberActiveForceLengthCurve`)
//! Five corners through `(l₀, y_min)`, the ascending limb's mid point, the shallow plateau
//! start `(l₁, …)` of slope `s`, the peak `(1, 1)` (slope 0), the descending limb's mid
//! point and `(l₂, y_min)`, with a shoulder half-width `0.05`; curviness 1 (`c = 0.9`).
//! Constant `y_min` outside `[l₀, l₂]`.
//!
//! ## Force–velocity (`ForceVelocityCurve`, `createFiberForceVelocityCurve`)
//! Four corners through `(−1, 0)` (slope `s_C`), `(−0.9, ·)` (slope `s_nearC`), `(0, 1)`
//! (slope `s_iso`), `(0.9, ·)` (slope `s_nearE`) and `(1, f_E)` (slope `s_E`), where the
//! near-`V_max` points lie on the average of the two slopes; linear beyond `±1`.
//! [`Millard2012::force_velocity_inverse`] inverts the same Bézier curve exactly (OpenSim's
//! `ForceVelocityInverseCurve` is that curve with the axes exchanged, used when
//! `fiber_damping = 0`).

use super::bezier::{scale_curviness, QuinticBezier, SegmentedCurve};
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Shoulder half-width of the active force–length plateau, as a fraction of the optimal
/// length (`createFiberActiveForceLengthCurve`: `xDelta = 0.05 x2`, from Winters et al. 2011).
pub const ACTIVE_SHOULDER_HALF_WIDTH: f64 = 0.05;
/// Slope factor of the ascending limb's mid point (`dydx01 = 1.25 (y1 − y0)/(x1 − x0)`).
pub const ACTIVE_ASCENDING_SLOPE_FACTOR: f64 = 1.25;
/// Curviness of the active force–length curve (`ActiveForceLengthCurve::buildCurve` passes 1).
pub const ACTIVE_CURVINESS: f64 = 1.0;
/// Normalised velocity of the near-`V_max` control points (`xNearC = −0.9`, `xNearE = 0.9`).
pub const FV_NEAR_VMAX: f64 = 0.9;
/// Default tendon stiffness × strain at `F_max` (`TendonForceLengthCurve`: `k_iso = 1.375/ε₀`).
pub const TENDON_DEFAULT_STIFFNESS_TIMES_STRAIN: f64 = 1.375;
/// Default normalised force at the end of the toe region (`TendonForceLengthCurve`: 2/3).
pub const TENDON_DEFAULT_TOE_FORCE: f64 = 2.0 / 3.0;
/// Default tendon curviness (`TendonForceLengthCurve`: 0.5).
pub const TENDON_DEFAULT_CURVINESS: f64 = 0.5;
/// Default passive fibre stiffness × strain range at `F_max` (`FiberForceLengthCurve`:
/// `k_iso = 2/(e₁ − e₀)`).
pub const FIBER_DEFAULT_STIFFNESS_TIMES_STRAIN: f64 = 2.0;
/// Default passive fibre stiffness at low force (`FiberForceLengthCurve`: 0.2).
pub const FIBER_DEFAULT_LOW_STIFFNESS: f64 = 0.2;
/// Default passive fibre curviness (`FiberForceLengthCurve`: 0.75).
pub const FIBER_DEFAULT_CURVINESS: f64 = 0.75;
/// Tendon toe foot at a tenth of the toe strain (`createTendonForceLengthCurve`).
const TENDON_FOOT_FRACTION: f64 = 0.1;
/// Passive fibre low-force region: a tenth of `1/k_iso` or of the strain range.
const FIBER_LOW_FRACTION: f64 = 0.1;

/// OpenSim `ActiveForceLengthCurve` properties (defaults as in OpenSim 4.6).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActiveForceLengthParams {
    /// Normalised fibre length `l₀` where the ascending limb starts (default 0.47 − 0.0259).
    pub min_norm_active_fiber_length: f64,
    /// Normalised fibre length `l₁` where the steep ascending limb meets the shallow one
    /// (default 0.73).
    pub transition_norm_fiber_length: f64,
    /// Normalised fibre length `l₂` where the descending limb ends (default 1.8123).
    pub max_norm_active_fiber_length: f64,
    /// Slope `s` of the shallow ascending limb (per `l̃`, default 0.8616).
    pub shallow_ascending_slope: f64,
    /// Value `y_min` outside the active range (default 0.1).
    pub minimum_value: f64,
}

impl Default for ActiveForceLengthParams {
    fn default() -> Self {
        ActiveForceLengthParams {
            min_norm_active_fiber_length: 0.47 - 0.0259,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
        }
    }
}

/// OpenSim `ForceVelocityCurve` properties (defaults as in OpenSim 4.6's
/// `Millard2012EquilibriumMuscle`). Slopes are `df_V/dṽ`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceVelocityParams {
    /// Slope `s_C` at `ṽ = −1` (in [0, 1), default 0).
    pub concentric_slope_at_vmax: f64,
    /// Slope `s_nearC` at `ṽ = −0.9` (in (s_C, 1], default 0.25).
    pub concentric_slope_near_vmax: f64,
    /// Slope `s_iso` at `ṽ = 0` (> 1, default 5).
    pub isometric_slope: f64,
    /// Slope `s_E` at `ṽ = 1` (in [0, f_E − 1), default 0).
    pub eccentric_slope_at_vmax: f64,
    /// Slope `s_nearE` at `ṽ = 0.9` (in [s_E, f_E − 1), default 0.15).
    pub eccentric_slope_near_vmax: f64,
    /// Multiplier `f_E` at `ṽ = 1` (> 1, default 1.4).
    pub max_eccentric_velocity_force_multiplier: f64,
    /// Curviness of the concentric corners (in [0, 1], default 0.6).
    pub concentric_curviness: f64,
    /// Curviness of the eccentric corners (in [0, 1], default 0.9).
    pub eccentric_curviness: f64,
}

impl Default for ForceVelocityParams {
    fn default() -> Self {
        ForceVelocityParams {
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
        }
    }
}

/// OpenSim `FiberForceLengthCurve` properties. The three optional ones are all set or all
/// left out (then OpenSim's defaults apply), as OpenSim requires.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FiberForceLengthParams {
    /// Fibre strain `e₀` where the passive force starts (default 0).
    pub strain_at_zero_force: f64,
    /// Fibre strain `e₁` at which the passive force is `F_max` (default 0.7).
    pub strain_at_one_norm_force: f64,
    /// Slope `k_low` at low force (per `l̃`; default `0.2` when unset).
    pub stiffness_at_low_force: Option<f64>,
    /// Slope `k_iso` at `F_max` (per `l̃`; default `2/(e₁ − e₀)` when unset).
    pub stiffness_at_one_norm_force: Option<f64>,
    /// Curviness (in [0, 1]; default 0.75 when unset).
    pub curviness: Option<f64>,
}

impl Default for FiberForceLengthParams {
    fn default() -> Self {
        FiberForceLengthParams {
            strain_at_zero_force: 0.0,
            strain_at_one_norm_force: 0.7,
            stiffness_at_low_force: None,
            stiffness_at_one_norm_force: None,
            curviness: None,
        }
    }
}

impl FiberForceLengthParams {
    /// `(k_low, k_iso, curviness)` in use: the given ones, or OpenSim's defaults if all unset.
    pub fn in_use(&self) -> (f64, f64, f64) {
        match (self.stiffness_at_low_force, self.stiffness_at_one_norm_force, self.curviness) {
            (Some(k_low), Some(k_iso), Some(c)) => (k_low, k_iso, c),
            _ => (
                FIBER_DEFAULT_LOW_STIFFNESS,
                FIBER_DEFAULT_STIFFNESS_TIMES_STRAIN / (self.strain_at_one_norm_force - self.strain_at_zero_force),
                FIBER_DEFAULT_CURVINESS,
            ),
        }
    }
}

/// OpenSim `TendonForceLengthCurve` properties. The three optional ones are all set or all
/// left out (then OpenSim's defaults apply).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TendonForceLengthParams {
    /// Tendon strain `ε₀` at `F_max` (default 0.049).
    pub strain_at_one_norm_force: f64,
    /// Slope `k_iso` of the linear region (per unit strain; default `1.375/ε₀` when unset).
    pub stiffness_at_one_norm_force: Option<f64>,
    /// Normalised force `f_toe` at the end of the toe region (in (0, 1); default 2/3).
    pub norm_force_at_toe_end: Option<f64>,
    /// Curviness (in [0, 1]; default 0.5 when unset).
    pub curviness: Option<f64>,
}

impl Default for TendonForceLengthParams {
    fn default() -> Self {
        TendonForceLengthParams {
            strain_at_one_norm_force: 0.049,
            stiffness_at_one_norm_force: None,
            norm_force_at_toe_end: None,
            curviness: None,
        }
    }
}

impl TendonForceLengthParams {
    /// `(k_iso, f_toe, curviness)` in use: the given ones, or OpenSim's defaults if all unset.
    pub fn in_use(&self) -> (f64, f64, f64) {
        match (self.stiffness_at_one_norm_force, self.norm_force_at_toe_end, self.curviness) {
            (Some(k), Some(f), Some(c)) => (k, f, c),
            _ => (
                TENDON_DEFAULT_STIFFNESS_TIMES_STRAIN / self.strain_at_one_norm_force,
                TENDON_DEFAULT_TOE_FORCE,
                TENDON_DEFAULT_CURVINESS,
            ),
        }
    }
}

/// Parameters of the Millard 2012 family; `Default` is OpenSim 4.6's
/// `Millard2012EquilibriumMuscle`. Each curve group also accepts OpenSim's class name as its
/// key (e.g. `"TendonForceLengthCurve"`), so the `curves` block of an OpenSim-derived muscle
/// table deserialises as is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Millard2012Params {
    /// Active force–length curve (OpenSim `ActiveForceLengthCurve`).
    #[serde(alias = "ActiveForceLengthCurve")]
    pub active_force_length: ActiveForceLengthParams,
    /// Force–velocity curve (OpenSim `ForceVelocityCurve`).
    #[serde(alias = "ForceVelocityCurve")]
    pub force_velocity: ForceVelocityParams,
    /// Passive fibre force–length curve (OpenSim `FiberForceLengthCurve`).
    #[serde(alias = "FiberForceLengthCurve")]
    pub fiber_force_length: FiberForceLengthParams,
    /// Tendon force–length curve (OpenSim `TendonForceLengthCurve`).
    #[serde(alias = "TendonForceLengthCurve")]
    pub tendon_force_length: TendonForceLengthParams,
    /// Fibre damping `β`: adds `β ṽ F_max` to the fibre force (dimensionless, ≥ 0; OpenSim
    /// `fiber_damping`, default 0.1). With 0, OpenSim needs non-zero force–velocity slopes at
    /// `±V_max` (it then inverts the curve).
    pub fiber_damping: f64,
    /// Lowest activation (dimensionless, in [0, 1); OpenSim `minimum_activation`, default 0.01).
    pub minimum_activation: f64,
}

impl Default for Millard2012Params {
    fn default() -> Self {
        Millard2012Params {
            active_force_length: ActiveForceLengthParams::default(),
            force_velocity: ForceVelocityParams::default(),
            fiber_force_length: FiberForceLengthParams::default(),
            tendon_force_length: TendonForceLengthParams::default(),
            fiber_damping: 0.1,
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

/// All three optional properties set, or none (OpenSim's rule).
fn all_or_none(field: &str, set: [bool; 3]) -> Result<(), FieldError> {
    if set.iter().all(|s| *s) || set.iter().all(|s| !*s) {
        Ok(())
    } else {
        Err(FieldError::new(field, "its optional stiffnesses and curviness must all be set or all be left out"))
    }
}

impl Millard2012Params {
    /// Checks every parameter against the conditions OpenSim's curve factory enforces
    /// (`SmoothSegmentedFunctionFactory::create…Curve`), including that every corner is
    /// C-shaped; `Err(FieldError::new(field, reason))` names the first bad one.
    pub fn validate(&self) -> Result<(), FieldError> {
        let root_eps = f64::EPSILON.sqrt();
        let a = &self.active_force_length;
        let (l0, l1, l2) =
            (a.min_norm_active_fiber_length, a.transition_norm_fiber_length, a.max_norm_active_fiber_length);
        check("active_force_length.min_norm_active_fiber_length", l0, l0 >= 0.0, "must be ≥ 0")?;
        check(
            "active_force_length.transition_norm_fiber_length",
            l1,
            l1 > l0 + root_eps && 1.0 > l1 + root_eps,
            "must lie between min_norm_active_fiber_length and 1",
        )?;
        check("active_force_length.max_norm_active_fiber_length", l2, l2 > 1.0 + root_eps, "must be > 1")?;
        check("active_force_length.minimum_value", a.minimum_value, a.minimum_value >= 0.0, "must be ≥ 0")?;
        let s = a.shallow_ascending_slope;
        let s_max = (1.0 - a.minimum_value) / (1.0 - l1);
        check(
            "active_force_length.shallow_ascending_slope",
            s,
            s >= 0.0 && s < s_max,
            &format!("must be in [0, (1 − minimum_value)/(1 − transition_norm_fiber_length)) = [0, {s_max})"),
        )?;

        let v = &self.force_velocity;
        let fe = v.max_eccentric_velocity_force_multiplier;
        check("force_velocity.max_eccentric_velocity_force_multiplier", fe, fe > 1.0, "must be > 1")?;
        let sc = v.concentric_slope_at_vmax;
        check("force_velocity.concentric_slope_at_vmax", sc, (0.0..1.0).contains(&sc), "must be in [0, 1)")?;
        let snc = v.concentric_slope_near_vmax;
        check(
            "force_velocity.concentric_slope_near_vmax",
            snc,
            snc > sc && snc <= 1.0,
            "must be in (concentric_slope_at_vmax, 1]",
        )?;
        check("force_velocity.isometric_slope", v.isometric_slope, v.isometric_slope > 1.0, "must be > 1")?;
        let se = v.eccentric_slope_at_vmax;
        check(
            "force_velocity.eccentric_slope_at_vmax",
            se,
            se >= 0.0 && se < fe - 1.0,
            "must be in [0, max_eccentric_velocity_force_multiplier − 1)",
        )?;
        let sne = v.eccentric_slope_near_vmax;
        check(
            "force_velocity.eccentric_slope_near_vmax",
            sne,
            sne >= se && sne < fe - 1.0,
            "must be in [eccentric_slope_at_vmax, max_eccentric_velocity_force_multiplier − 1)",
        )?;
        for (name, c) in
            [("concentric_curviness", v.concentric_curviness), ("eccentric_curviness", v.eccentric_curviness)]
        {
            check(&format!("force_velocity.{name}"), c, (0.0..=1.0).contains(&c), "must be in [0, 1]")?;
        }

        let f = &self.fiber_force_length;
        all_or_none(
            "fiber_force_length",
            [f.stiffness_at_low_force.is_some(), f.stiffness_at_one_norm_force.is_some(), f.curviness.is_some()],
        )?;
        let (e0, e1) = (f.strain_at_zero_force, f.strain_at_one_norm_force);
        check("fiber_force_length.strain_at_zero_force", e0, true, "must be finite")?;
        check("fiber_force_length.strain_at_one_norm_force", e1, e1 > e0, "must be > strain_at_zero_force")?;
        let (k_low, k_iso, c) = f.in_use();
        check(
            "fiber_force_length.stiffness_at_one_norm_force",
            k_iso,
            k_iso > 1.0 / (e1 - e0),
            "must be > 1/(strain_at_one_norm_force − strain_at_zero_force)",
        )?;
        check(
            "fiber_force_length.stiffness_at_low_force",
            k_low,
            k_low > 0.0 && k_low < 1.0 / (e1 - e0),
            "must be in (0, 1/(strain_at_one_norm_force − strain_at_zero_force))",
        )?;
        check("fiber_force_length.curviness", c, (0.0..=1.0).contains(&c), "must be in [0, 1]")?;

        let t = &self.tendon_force_length;
        all_or_none(
            "tendon_force_length",
            [t.stiffness_at_one_norm_force.is_some(), t.norm_force_at_toe_end.is_some(), t.curviness.is_some()],
        )?;
        let e = t.strain_at_one_norm_force;
        check("tendon_force_length.strain_at_one_norm_force", e, e > 0.0, "must be > 0")?;
        let (k, f_toe, c) = t.in_use();
        check(
            "tendon_force_length.stiffness_at_one_norm_force",
            k,
            k > 1.0 / e,
            "must be > 1/strain_at_one_norm_force",
        )?;
        check("tendon_force_length.norm_force_at_toe_end", f_toe, f_toe > 0.0 && f_toe < 1.0, "must be in (0, 1)")?;
        check("tendon_force_length.curviness", c, (0.0..=1.0).contains(&c), "must be in [0, 1]")?;

        check("fiber_damping", self.fiber_damping, self.fiber_damping >= 0.0, "must be ≥ 0")?;
        if self.fiber_damping == 0.0 && (sc <= 0.0 || se <= 0.0) {
            return Err(FieldError::new(
                "fiber_damping",
                "is 0, so force_velocity.concentric_slope_at_vmax and eccentric_slope_at_vmax must be > 0 \
                 (OpenSim then inverts the force–velocity curve)",
            ));
        }
        let m = self.minimum_activation;
        check("minimum_activation", m, (0.0..1.0).contains(&m), "must be in [0, 1)")?;
        Millard2012::build(self).map(|_| ())
    }
}

/// The Millard 2012 curves built from [`Millard2012Params`] (control points computed once);
/// serialised as its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(into = "Millard2012Params")]
pub struct Millard2012 {
    /// The parameters the curves were built from.
    pub params: Millard2012Params,
    tendon: SegmentedCurve<2>,
    passive: SegmentedCurve<2>,
    active: SegmentedCurve<5>,
    force_velocity: SegmentedCurve<4>,
}

impl From<Millard2012> for Millard2012Params {
    fn from(m: Millard2012) -> Self {
        m.params
    }
}

impl Default for Millard2012 {
    fn default() -> Self {
        Millard2012::build(&Millard2012Params::default()).expect("OpenSim's default Millard curves are valid")
    }
}

/// A corner, with an error naming the curve.
fn corner(curve: &str, p0: (f64, f64, f64), p1: (f64, f64, f64), c: f64) -> Result<QuinticBezier, FieldError> {
    QuinticBezier::corner(p0.0, p0.1, p0.2, p1.0, p1.1, p1.2, c).map_err(|e| FieldError::new(curve, e))
}

impl Millard2012 {
    /// Validates `params` and builds the curves.
    pub fn new(params: &Millard2012Params) -> Result<Self, FieldError> {
        params.validate()?;
        Millard2012::build(params)
    }

    /// Builds the control points (errors only on a corner that is not C-shaped).
    fn build(params: &Millard2012Params) -> Result<Self, FieldError> {
        Ok(Millard2012 {
            params: *params,
            tendon: Self::build_tendon(&params.tendon_force_length)?,
            passive: Self::build_passive(&params.fiber_force_length)?,
            active: Self::build_active(&params.active_force_length)?,
            force_velocity: Self::build_force_velocity(&params.force_velocity)?,
        })
    }

    fn build_tendon(t: &TendonForceLengthParams) -> Result<SegmentedCurve<2>, FieldError> {
        let (k_iso, y_toe, curviness) = t.in_use();
        let c = scale_curviness(curviness);
        let x_iso = 1.0 + t.strain_at_one_norm_force;
        let x_toe = (y_toe - 1.0) / k_iso + x_iso;
        let x_foot = 1.0 + (x_toe - 1.0) * TENDON_FOOT_FRACTION;
        let y_toe_mid = 0.5 * y_toe;
        let x_toe_mid = (y_toe_mid - 1.0) / k_iso + x_iso;
        let dydx_toe_mid = y_toe_mid / (x_toe_mid - x_foot);
        let x_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot);
        let y_ctrl = dydx_toe_mid * (x_ctrl - x_foot);
        let name = "tendon_force_length";
        let p0 = (1.0, 0.0, 0.0);
        let p1 = (x_ctrl, y_ctrl, dydx_toe_mid);
        let p2 = (x_toe, y_toe, k_iso);
        Ok(SegmentedCurve::new([corner(name, p0, p1, c)?, corner(name, p1, p2, c)?], p0, p2))
    }

    fn build_passive(f: &FiberForceLengthParams) -> Result<SegmentedCurve<2>, FieldError> {
        let (k_low, k_iso, curviness) = f.in_use();
        let c = scale_curviness(curviness);
        let x_zero = 1.0 + f.strain_at_zero_force;
        let x_iso = 1.0 + f.strain_at_one_norm_force;
        let dx = (FIBER_LOW_FRACTION / k_iso).min(FIBER_LOW_FRACTION * (x_iso - x_zero));
        let x_low = x_zero + dx;
        let x_foot = x_zero + 0.5 * (x_low - x_zero);
        let y_low = k_low * (x_low - x_foot);
        let name = "fiber_force_length";
        let p0 = (x_zero, 0.0, 0.0);
        let p1 = (x_low, y_low, k_low);
        let p2 = (x_iso, 1.0, k_iso);
        Ok(SegmentedCurve::new([corner(name, p0, p1, c)?, corner(name, p1, p2, c)?], p0, p2))
    }

    fn build_active(a: &ActiveForceLengthParams) -> Result<SegmentedCurve<5>, FieldError> {
        let c = scale_curviness(ACTIVE_CURVINESS);
        let (x0, x1, x2, x3) =
            (a.min_norm_active_fiber_length, a.transition_norm_fiber_length, 1.0, a.max_norm_active_fiber_length);
        let (ylow, dydx) = (a.minimum_value, a.shallow_ascending_slope);
        let x_delta = ACTIVE_SHOULDER_HALF_WIDTH * x2;
        let xs = x2 - x_delta;
        let y1 = 1.0 - dydx * (xs - x1);
        let p01 = (x0 + 0.5 * (x1 - x0), 0.5 * y1, ACTIVE_ASCENDING_SLOPE_FACTOR * y1 / (x1 - x0));
        let p1s = (x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1), dydx);
        let p2 = (x2, 1.0, 0.0);
        let p23 = ((x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta)), 0.5, -1.0 / ((x3 - x_delta) - (x2 + x_delta)));
        let (start, end) = ((x0, ylow, 0.0), (x3, ylow, 0.0));
        let name = "active_force_length";
        Ok(SegmentedCurve::new(
            [
                corner(name, start, p01, c)?,
                corner(name, p01, p1s, c)?,
                corner(name, p1s, p2, c)?,
                corner(name, p2, p23, c)?,
                corner(name, p23, end, c)?,
            ],
            start,
            end,
        ))
    }

    fn build_force_velocity(v: &ForceVelocityParams) -> Result<SegmentedCurve<4>, FieldError> {
        let (cc, ce) = (scale_curviness(v.concentric_curviness), scale_curviness(v.eccentric_curviness));
        let fe = v.max_eccentric_velocity_force_multiplier;
        let (sc, snc, se, sne) = (
            v.concentric_slope_at_vmax,
            v.concentric_slope_near_vmax,
            v.eccentric_slope_at_vmax,
            v.eccentric_slope_near_vmax,
        );
        let dxc = -FV_NEAR_VMAX - (-1.0);
        let dxe = FV_NEAR_VMAX - 1.0;
        let start = (-1.0, 0.0, sc);
        let near_c = (-FV_NEAR_VMAX, 0.5 * snc * dxc + 0.5 * sc * dxc, snc);
        let iso = (0.0, 1.0, v.isometric_slope);
        let near_e = (FV_NEAR_VMAX, fe + 0.5 * sne * dxe + 0.5 * se * dxe, sne);
        let end = (1.0, fe, se);
        let name = "force_velocity";
        Ok(SegmentedCurve::new(
            [
                corner(name, start, near_c, cc)?,
                corner(name, near_c, iso, cc)?,
                corner(name, iso, near_e, ce)?,
                corner(name, near_e, end, ce)?,
            ],
            start,
            end,
        ))
    }

    /// Normalised tendon force `f̃_T(ε)` (zero for `ε ≤ 0`, linear beyond the toe).
    pub fn tendon_force(&self, strain: f64) -> f64 {
        self.tendon.value(1.0 + strain)
    }

    /// Tendon stiffness `df̃_T/dε`.
    pub fn tendon_force_slope(&self, strain: f64) -> f64 {
        self.tendon.slope(1.0 + strain)
    }

    /// `(f̃_T(ε), df̃_T/dε)` from one inversion of the curve: the values of
    /// [`Self::tendon_force`] and [`Self::tendon_force_slope`].
    pub fn tendon_force_value_slope(&self, strain: f64) -> (f64, f64) {
        self.tendon.value_slope(1.0 + strain)
    }

    /// Inverse of [`Self::tendon_force`]: the strain at which the normalised tendon force is
    /// `force`, by Newton/bisection on the Bézier parameter (converged to machine precision);
    /// `0` (slack) for `force ≤ 0`.
    pub fn tendon_strain(&self, force: f64) -> f64 {
        self.tendon.solve_x(force) - 1.0
    }

    /// Active force–length multiplier `f_L(l̃)` (`minimum_value` outside the active range).
    pub fn active_force_length(&self, l: f64) -> f64 {
        self.active.value(l)
    }

    /// `df_L/dl̃`.
    pub fn active_force_length_slope(&self, l: f64) -> f64 {
        self.active.slope(l)
    }

    /// Passive fibre force `f_PE(l̃)` (zero below `1 + strain_at_zero_force`).
    pub fn passive_force_length(&self, l: f64) -> f64 {
        self.passive.value(l)
    }

    /// `df_PE/dl̃`.
    pub fn passive_force_length_slope(&self, l: f64) -> f64 {
        self.passive.slope(l)
    }

    /// Force–velocity multiplier `f_V(ṽ)` (linear beyond `ṽ = ±1` with the end slopes).
    pub fn force_velocity(&self, v: f64) -> f64 {
        self.force_velocity.value(v)
    }

    /// `df_V/dṽ`.
    pub fn force_velocity_slope(&self, v: f64) -> f64 {
        self.force_velocity.slope(v)
    }

    /// `(f_V(ṽ), df_V/dṽ)` at one inversion of the Bézier parameter.
    pub fn force_velocity_value_slope(&self, v: f64) -> (f64, f64) {
        self.force_velocity.value_slope(v)
    }

    /// Inverse of [`Self::force_velocity`]: the `ṽ` at which the multiplier is `fv`. Inside
    /// `[0, f_E]` the Bézier curve is inverted exactly (equal to OpenSim's
    /// `ForceVelocityInverseCurve`); beyond, the linear continuation is inverted, or — when the
    /// end slope is zero, as by default — the end `ṽ = −1` (for `fv < 0`) or `ṽ = 1` (for
    /// `fv > f_E`) is returned.
    pub fn force_velocity_inverse(&self, fv: f64) -> f64 {
        self.force_velocity.solve_x(fv)
    }

    /// The normalised velocity `ṽ` at which `a f_V(ṽ) + k ṽ = z` (activation `a ≥ 0`, damping
    /// per unit active force–length factor `k > 0` finite): the damped force balance solved in
    /// one inversion of the Bézier curve's combination `a y + k x`
    /// ([`SegmentedCurve::solve_combination`]).
    pub(crate) fn damped_force_velocity_inverse(&self, a: f64, k: f64, z: f64) -> f64 {
        self.force_velocity.solve_combination(a, k, z)
    }

    /// Lowest activation (OpenSim `minimum_activation`).
    pub fn minimum_activation(&self) -> f64 {
        self.params.minimum_activation
    }

    /// `f_E`, the multiplier at `ṽ = 1` (OpenSim `max_eccentric_velocity_force_multiplier`).
    pub fn max_eccentric_multiplier(&self) -> f64 {
        self.params.force_velocity.max_eccentric_velocity_force_multiplier
    }

    /// Fibre damping `β` (OpenSim `fiber_damping`).
    pub fn fiber_damping(&self) -> f64 {
        self.params.fiber_damping
    }
}
