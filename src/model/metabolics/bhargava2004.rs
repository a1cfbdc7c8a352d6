//! Bhargava, Pandy & Anderson 2004 muscle energy rate, as OpenSim 4.6's
//! `Bhargava2004MuscleMetabolicsProbe` computes it. Rates are in W directly.
//!
//! With `k` = `muscle_effort_scaling_factor`, `a = k·activation`, `u = k·excitation`,
//! `F_act = k·(active fibre force)`, `F_tot = F_act + F_passive` (the passive part unscaled),
//! `l̃ = L_M / L_opt`, `f_L` the active force–length factor, `r` the slow-twitch ratio (no
//! other recruitment model) and `m` the muscle mass:
//!
//! 1. Recruitment `u_ST = r sin(πu/2)`, `u_FT = (1 − r)(1 − cos(πu/2))`.
//! 2. Activation heat `Ȧ = m (A_ST u_ST + A_FT u_FT)` (the decay function of the paper fixed
//!    at 1, as Anderson & Pandy 1999 and OpenSim).
//! 3. Maintenance heat `Ṁ = m g(l̃) (M_ST u_ST + M_FT u_FT)`, `g` a piecewise-linear function
//!    of `l̃` ([`Bhargava2004::normalized_fiber_length_dependence_on_maintenance_rate`]).
//! 4. Shortening heat `Ṡ = −α v_M` with, for `F_iso = a f_L F_max`:
//!    `use_force_dependent_shortening_prop_constant`: `α = 0.16 F_iso + 0.18 F_tot` when
//!    shortening (`v_M ≤ 0`), `0.157 F_tot` when lengthening; otherwise `α = 0.25 F_tot`
//!    when shortening, 0 when lengthening.
//! 5. Work `Ẇ = −F_act v_M` if `include_negative_mechanical_work` or `v_M ≤ 0`, else 0 (no
//!    clamp of `F_act` here, unlike Umberger).
//! 6. `forbid_negative_total_power`: every term computed, and if `Ȧ + Ṁ + Ṡ + Ẇ < 0` then
//!    `Ṡ ← Ṡ − (Ȧ + Ṁ + Ṡ + Ẇ)`.
//! 7. Heat `Ḣ = Ȧ + Ṁ + Ṡ`, at least `1 W/kg · m` with `enforce_minimum_heat_rate_per_muscle`
//!    when all three heat terms are on.
//! 8. `Ė = Ḣ (or the heat terms on) + Ẇ if on`.

use super::{recruitment, CommonOptions, MuscleParameters, MuscleProperties, MuscleRates, MuscleState, Resolver};
use super::{DEFAULT_BASAL_COEFFICIENT, MINIMUM_HEAT_RATE_W_PER_KG};
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Activation heat constant of slow-twitch fibres `A_ST` (W/kg; Bhargava et al. 2004,
/// OpenSim's default).
pub const ACTIVATION_CONSTANT_SLOW_TWITCH: f64 = 40.0;
/// Activation heat constant of fast-twitch fibres `A_FT` (W/kg).
pub const ACTIVATION_CONSTANT_FAST_TWITCH: f64 = 133.0;
/// Maintenance heat constant of slow-twitch fibres `M_ST` (W/kg).
pub const MAINTENANCE_CONSTANT_SLOW_TWITCH: f64 = 74.0;
/// Maintenance heat constant of fast-twitch fibres `M_FT` (W/kg).
pub const MAINTENANCE_CONSTANT_FAST_TWITCH: f64 = 111.0;

/// OpenSim's default `g(l̃)`: through (0, 0.5), (0.5, 0.5), (1, 1), (1.5, 0), (2, 0)
/// (Bhargava et al. 2004, Fig. 2), extrapolated linearly.
pub const DEFAULT_MAINTENANCE_FIBRE_LENGTH_DEPENDENCE: [[f64; 2]; 5] =
    [[0.0, 0.5], [0.5, 0.5], [1.0, 1.0], [1.5, 0.0], [2.0, 0.0]];

/// Shortening heat coefficients (Bhargava et al. 2004; Uchida et al. 2016 for the
/// force-dependent form): `α = 0.16 F_iso + 0.18 F_tot` shortening, `0.157 F_tot`
/// lengthening; the constant form `0.25 F_tot` shortening.
const ALPHA_ISO_SHORTENING: f64 = 0.16;
const ALPHA_TOTAL_SHORTENING: f64 = 0.18;
const ALPHA_TOTAL_LENGTHENING: f64 = 0.157;
const ALPHA_CONSTANT_SHORTENING: f64 = 0.25;

/// OpenSim's smallest knot spacing in a `PiecewiseLinearFunction`'s slopes.
const MIN_KNOT_SPACING: f64 = 1e-7;

/// Settings of OpenSim 4.6's `Bhargava2004MuscleMetabolicsProbe`, its property names and
/// defaults (`Default`). Partial JSON is allowed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bhargava2004 {
    /// Include the activation heat `Ȧ` (default true).
    pub activation_rate_on: bool,
    /// Include the maintenance heat `Ṁ` (default true).
    pub maintenance_rate_on: bool,
    /// Include the shortening heat `Ṡ` (default true).
    pub shortening_rate_on: bool,
    /// Add the basal rate to the total (default true).
    pub basal_rate_on: bool,
    /// Include the mechanical work rate `Ẇ` (default true).
    pub mechanical_work_rate_on: bool,
    /// Floor each muscle's heat at 1 W/kg when all three heat terms are on (default true).
    pub enforce_minimum_heat_rate_per_muscle: bool,
    /// `g(l̃)` as `[l̃, g]` points (≥ 2, `l̃` strictly increasing), linear between them and
    /// extrapolated with the end segments' slopes (OpenSim's `PiecewiseLinearFunction`);
    /// default [`DEFAULT_MAINTENANCE_FIBRE_LENGTH_DEPENDENCE`].
    pub normalized_fiber_length_dependence_on_maintenance_rate: Vec<[f64; 2]>,
    /// The force-dependent shortening heat coefficient (default false).
    pub use_force_dependent_shortening_prop_constant: bool,
    /// Basal coefficient `c` (W/kg^p; default 1.2).
    pub basal_coefficient: f64,
    /// Basal exponent `p` (default 1).
    pub basal_exponent: f64,
    /// `k` (default 1).
    pub muscle_effort_scaling_factor: f64,
    /// Lengthening fibres do negative work (default true).
    pub include_negative_mechanical_work: bool,
    /// Each muscle's rate kept ≥ 0 by raising its shortening heat (default true).
    pub forbid_negative_total_power: bool,
}

impl Default for Bhargava2004 {
    fn default() -> Self {
        Bhargava2004 {
            activation_rate_on: true,
            maintenance_rate_on: true,
            shortening_rate_on: true,
            basal_rate_on: true,
            mechanical_work_rate_on: true,
            enforce_minimum_heat_rate_per_muscle: true,
            normalized_fiber_length_dependence_on_maintenance_rate: DEFAULT_MAINTENANCE_FIBRE_LENGTH_DEPENDENCE
                .to_vec(),
            use_force_dependent_shortening_prop_constant: false,
            basal_coefficient: DEFAULT_BASAL_COEFFICIENT,
            basal_exponent: 1.0,
            muscle_effort_scaling_factor: 1.0,
            include_negative_mechanical_work: true,
            forbid_negative_total_power: true,
        }
    }
}

/// One muscle's parameters as this model reads them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Muscle {
    /// `F_max` (N).
    pub f_max_n: f64,
    /// `L_opt` (m).
    pub l_opt_m: f64,
    /// `m` (kg).
    pub mass_kg: f64,
    /// `r`.
    pub slow_twitch_ratio: f64,
    /// `A_ST`, `A_FT`, `M_ST`, `M_FT` (W/kg).
    pub constants: [f64; 4],
}

impl Muscle {
    /// The parameters of the muscle at field path `prefix`; an error names the missing
    /// properties (`f_max`, `l_opt`).
    pub fn resolve(prefix: &str, p: &MuscleProperties, q: &MuscleParameters) -> Result<Self, FieldError> {
        let mut r = Resolver::new(prefix, "bhargava2004");
        let f_max_n = r.property("f_max", p.f_max_n);
        let l_opt_m = r.property("l_opt", p.l_opt_m);
        let mass_kg = r.mass(p, q);
        r.finish()?;
        Ok(Muscle {
            f_max_n,
            l_opt_m,
            mass_kg,
            slow_twitch_ratio: q.ratio_slow_twitch_fibers,
            constants: [
                q.activation_constant_slow_twitch,
                q.activation_constant_fast_twitch,
                q.maintenance_constant_slow_twitch,
                q.maintenance_constant_fast_twitch,
            ],
        })
    }
}

/// OpenSim's `PiecewiseLinearFunction` through `points`: on segment `k`,
/// `y_k + b_k (x − x_k)` with `b_k = (y_{k+1} − y_k)/max(10⁻⁷, x_{k+1} − x_k)`; below the
/// first point the first segment's line, above the last the last segment's.
pub fn piecewise_linear(points: &[[f64; 2]], x: f64) -> f64 {
    let n = points.len();
    let slope = |k: usize| (points[k + 1][1] - points[k][1]) / (points[k + 1][0] - points[k][0]).max(MIN_KNOT_SPACING);
    if x <= points[0][0] {
        return points[0][1] + (x - points[0][0]) * slope(0);
    }
    if x >= points[n - 1][0] {
        return points[n - 1][1] + (x - points[n - 1][0]) * slope(n - 2);
    }
    // The segment with x_k ≤ x < x_{k+1} (the points are few: a linear scan).
    let k = (0..n - 1).rfind(|&k| points[k][0] <= x).unwrap_or(0);
    points[k][1] + (x - points[k][0]) * slope(k)
}

impl Bhargava2004 {
    /// The options shared with Umberger 2010.
    pub fn common(&self) -> CommonOptions {
        common_options!(self)
    }

    /// The common checks, and `g`'s points: ≥ 2, finite, `l̃` strictly increasing.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.common().validate()?;
        let field = "normalized_fiber_length_dependence_on_maintenance_rate";
        let pts = &self.normalized_fiber_length_dependence_on_maintenance_rate;
        if pts.len() < 2 {
            return Err(FieldError::new(field, format!("needs at least 2 points, got {}", pts.len())));
        }
        if let Some(k) = pts.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(FieldError::new(format!("{field}[{k}]"), "must be finite"));
        }
        if let Some(k) = (1..pts.len()).find(|&k| pts[k][0] <= pts[k - 1][0]) {
            return Err(FieldError::new(
                format!("{field}[{k}]"),
                format!("fibre lengths must increase strictly: {} after {}", pts[k][0], pts[k - 1][0]),
            ));
        }
        Ok(())
    }

    /// The rates of muscle `m` at state `x` (W), by part (see the module docs).
    pub(crate) fn muscle_rates(&self, m: &Muscle, x: &MuscleState) -> MuscleRates {
        let k = self.muscle_effort_scaling_factor;
        let a = k * x.activation;
        let u = k * x.excitation;
        let f_act = k * x.active_fibre_force_n;
        let f_passive = x.fibre_force_n - x.active_fibre_force_n;
        let f_tot = f_act + f_passive;
        let l_norm = x.fibre_length_m / m.l_opt_m;
        let v = x.fibre_velocity_m_per_s;
        let r = m.slow_twitch_ratio;
        let (u_st, u_ft) = recruitment(r, u);
        let f_iso = a * x.active_force_length * m.f_max_n;
        let [a_st, a_ft, m_st, m_ft] = m.constants;
        let forbid = self.forbid_negative_total_power;

        let mut act = 0.0;
        if forbid || self.activation_rate_on {
            act = m.mass_kg * (a_st * u_st + a_ft * u_ft);
        }
        let mut mnt = 0.0;
        if forbid || self.maintenance_rate_on {
            let g = piecewise_linear(&self.normalized_fiber_length_dependence_on_maintenance_rate, l_norm);
            mnt = m.mass_kg * g * (m_st * u_st + m_ft * u_ft);
        }
        let mut sh = 0.0;
        if forbid || self.shortening_rate_on {
            let alpha = match (self.use_force_dependent_shortening_prop_constant, v <= 0.0) {
                (true, true) => ALPHA_ISO_SHORTENING * f_iso + ALPHA_TOTAL_SHORTENING * f_tot,
                (true, false) => ALPHA_TOTAL_LENGTHENING * f_tot,
                (false, true) => ALPHA_CONSTANT_SHORTENING * f_tot,
                (false, false) => 0.0,
            };
            sh = -alpha * v;
        }
        let mut w = 0.0;
        if (forbid || self.mechanical_work_rate_on) && (self.include_negative_mechanical_work || v <= 0.0) {
            w = -f_act * v;
        }
        if forbid {
            let before = act + mnt + sh + w;
            if before < 0.0 {
                sh -= before;
            }
        }

        let all_heats = self.activation_rate_on && self.maintenance_rate_on && self.shortening_rate_on;
        let heat = act + mnt + sh;
        let floor = MINIMUM_HEAT_RATE_W_PER_KG * m.mass_kg;
        let floored = if self.enforce_minimum_heat_rate_per_muscle && heat < floor && all_heats { floor } else { heat };
        let on = |flag: bool, v: f64| if flag { v } else { 0.0 };
        let (act_on, mnt_on, sh_on) =
            (on(self.activation_rate_on, act), on(self.maintenance_rate_on, mnt), on(self.shortening_rate_on, sh));
        let mut e = if all_heats { floored } else { act_on + mnt_on + sh_on };
        e += on(self.mechanical_work_rate_on, w);
        MuscleRates {
            activation_maintenance_w: act_on + mnt_on,
            maintenance_w: mnt_on,
            shortening_w: sh_on,
            work_w: on(self.mechanical_work_rate_on, w),
            minimum_heat_w: on(all_heats, floored - heat),
            total_w: e,
        }
    }
}
