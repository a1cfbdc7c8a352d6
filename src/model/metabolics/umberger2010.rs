//! Umberger 2003/2010 muscle energy rate, as OpenSim 4.6's
//! `Umberger2010MuscleMetabolicsProbe` computes it, with the Uchida et al. 2016 options.
//!
//! Rates are in W per kg of muscle, then multiplied by the muscle's mass `m`. With
//! `k` = `muscle_effort_scaling_factor`, `a = k·activation`, `u = k·excitation`,
//! `l̃ = L_M / L_opt`, `ṽ = v_M / L_opt` (optimal lengths per second, **not** divided by
//! `V_max`; Umberger 2003, p. 101), `f_L` the active force–length factor, `S` =
//! `aerobic_factor` and `r` the slow-twitch ratio:
//!
//! 1. `A = u` if `u > a`, else `(u + a)/2`.
//! 2. With `use_bhargava_recruitment_model` (Bhargava et al. 2004): `r ← 1` if `u = 0`, else
//!    `r ← r sin(πu/2) / (r sin(πu/2) + (1 − r)(1 − cos(πu/2)))`.
//! 3. Activation–maintenance heat, `h = 128 (1 − r) + 25`:
//!    `Ḣ_AM = S A^0.6 h` for `l̃ ≤ 1`, `S A^0.6 (0.4 h + 0.6 h f_L)` for `l̃ > 1`.
//! 4. Shortening heat, `α_ST = 100 / (V_max/2.5)`, `α_FT = 153 / V_max` (`V_max` in L_opt/s):
//!    shortening (`ṽ ≤ 0`): `Ḣ_SL = S A² (min(−α_ST ṽ, 100) r − α_FT ṽ (1 − r))`;
//!    lengthening: `Ḣ_SL = S A c α_ST ṽ` with `c = 4` if `include_negative_mechanical_work`,
//!    else `0.3`; both × `f_L` when `l̃ > 1`.
//! 5. Work: `Ẇ = −max(k F_act, 0) v_M / m` if `include_negative_mechanical_work` or `v_M ≤ 0`,
//!    else 0.
//! 6. `forbid_negative_total_power`: every term above is computed (switched on or not), and
//!    if `Ḣ_AM + Ḣ_SL + Ẇ < 0` then `Ḣ_SL ← Ḣ_SL − (Ḣ_AM + Ḣ_SL + Ẇ)`.
//! 7. Heat `Ḣ = Ḣ_AM + Ḣ_SL`, raised to 1 W/kg by `enforce_minimum_heat_rate_per_muscle`
//!    when both heat terms are on.
//! 8. `Ė = m (Ḣ or the heat terms on, + Ẇ if on)` (W).

use super::{
    finite, positive, recruitment, CommonOptions, MuscleParameters, MuscleProperties, MuscleRates, MuscleState,
    Resolver,
};
use super::{DEFAULT_BASAL_COEFFICIENT, MINIMUM_HEAT_RATE_W_PER_KG};
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// OpenSim's default `aerobic_factor` `S` = 1.5: aerobic activity (Umberger et al. 2003).
pub const DEFAULT_AEROBIC_FACTOR: f64 = 1.5;

/// Cap of the slow-twitch shortening heat coefficient `min(−α_ST ṽ, ·)` (W/kg; Umberger et
/// al. 2003, p. 104).
pub const MAX_SLOW_TWITCH_SHORTENING_RATE_W_PER_KG: f64 = 100.0;

/// Ratio of fast- to slow-twitch maximum shortening velocity (Umberger et al. 2003:
/// `V_max,ST = V_max / 2.5`).
pub const FAST_TO_SLOW_VMAX_RATIO: f64 = 2.5;

/// Lengthening heat coefficient relative to `α_ST` with negative work included (Uchida et al.
/// 2016) and without it (Umberger 2010).
pub const LENGTHENING_COEFFICIENT_WITH_NEGATIVE_WORK: f64 = 4.0;
/// See [`LENGTHENING_COEFFICIENT_WITH_NEGATIVE_WORK`].
pub const LENGTHENING_COEFFICIENT_WITHOUT_NEGATIVE_WORK: f64 = 0.3;

/// Settings of OpenSim 4.6's `Umberger2010MuscleMetabolicsProbe`, its property names, and
/// its defaults (`Default`). Partial JSON is allowed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Umberger2010 {
    /// Include the activation–maintenance heat `Ḣ_AM` (default true).
    pub activation_maintenance_rate_on: bool,
    /// Include the shortening/lengthening heat `Ḣ_SL` (default true).
    pub shortening_rate_on: bool,
    /// Add the basal rate to the total (default true).
    pub basal_rate_on: bool,
    /// Include the mechanical work rate `Ẇ` (default true).
    pub mechanical_work_rate_on: bool,
    /// Floor each muscle's heat at 1 W/kg when both heat terms are on (default true).
    pub enforce_minimum_heat_rate_per_muscle: bool,
    /// `S` (default [`DEFAULT_AEROBIC_FACTOR`]; 1 for anaerobic activity).
    pub aerobic_factor: f64,
    /// Basal coefficient `c` (W/kg^p; default 1.2).
    pub basal_coefficient: f64,
    /// Basal exponent `p` (default 1).
    pub basal_exponent: f64,
    /// `k` (default 1).
    pub muscle_effort_scaling_factor: f64,
    /// Slow-twitch fraction recruited with excitation (Bhargava et al. 2004; OpenSim 4.6
    /// default **true**).
    #[serde(alias = "use_Bhargava_recruitment_model")]
    pub use_bhargava_recruitment_model: bool,
    /// Lengthening fibres do negative work, and the lengthening heat uses `c = 4` (default
    /// true).
    pub include_negative_mechanical_work: bool,
    /// Each muscle's rate kept ≥ 0 by raising its shortening heat (default true).
    pub forbid_negative_total_power: bool,
}

impl Default for Umberger2010 {
    fn default() -> Self {
        Umberger2010 {
            activation_maintenance_rate_on: true,
            shortening_rate_on: true,
            basal_rate_on: true,
            mechanical_work_rate_on: true,
            enforce_minimum_heat_rate_per_muscle: true,
            aerobic_factor: DEFAULT_AEROBIC_FACTOR,
            basal_coefficient: DEFAULT_BASAL_COEFFICIENT,
            basal_exponent: 1.0,
            muscle_effort_scaling_factor: 1.0,
            use_bhargava_recruitment_model: true,
            include_negative_mechanical_work: true,
            forbid_negative_total_power: true,
        }
    }
}

/// One muscle's parameters as this model reads them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Muscle {
    /// `L_opt` (m).
    pub l_opt_m: f64,
    /// `V_max` (L_opt/s).
    pub max_contraction_velocity_per_s: f64,
    /// `m` (kg).
    pub mass_kg: f64,
    /// `r` (before recruitment).
    pub slow_twitch_ratio: f64,
}

impl Muscle {
    /// The parameters of the muscle at field path `prefix`; an error names the missing
    /// properties (`l_opt`, `max_contraction_velocity`, and `f_max` when the mass is not
    /// provided).
    pub fn resolve(prefix: &str, p: &MuscleProperties, q: &MuscleParameters) -> Result<Self, FieldError> {
        let mut r = Resolver::new(prefix, "umberger2010");
        let l_opt_m = r.property("l_opt", p.l_opt_m);
        let max_contraction_velocity_per_s = r.property("max_contraction_velocity", p.max_contraction_velocity_per_s);
        let mass_kg = r.mass(p, q);
        r.finish()?;
        Ok(Muscle { l_opt_m, max_contraction_velocity_per_s, mass_kg, slow_twitch_ratio: q.ratio_slow_twitch_fibers })
    }
}

/// The slow-twitch fraction recruited at excitation `u` (Bhargava et al. 2004): 1 at `u = 0`,
/// else `r sin(πu/2) / (r sin(πu/2) + (1 − r)(1 − cos(πu/2)))`.
pub fn recruited_slow_twitch_ratio(r: f64, u: f64) -> f64 {
    if u == 0.0 {
        return 1.0;
    }
    let (slow, fast) = recruitment(r, u);
    slow / (slow + fast)
}

impl Umberger2010 {
    /// The options shared with Bhargava 2004.
    pub fn common(&self) -> CommonOptions {
        common_options!(self)
    }

    /// The common checks, and `S` finite and > 0.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.common().validate()?;
        finite("aerobic_factor", self.aerobic_factor)?;
        positive("aerobic_factor", self.aerobic_factor)
    }

    /// The rates of muscle `m` at state `x` (W), by part (see the module docs).
    pub(crate) fn muscle_rates(&self, m: &Muscle, x: &MuscleState) -> MuscleRates {
        let k = self.muscle_effort_scaling_factor;
        let a = k * x.activation;
        let u = k * x.excitation;
        let f_act = (k * x.active_fibre_force_n).max(0.0);
        let l_norm = x.fibre_length_m / m.l_opt_m;
        let v = x.fibre_velocity_m_per_s;
        let v_norm = v / m.l_opt_m;
        let f_l = x.active_force_length;
        let s = self.aerobic_factor;
        let forbid = self.forbid_negative_total_power;

        let big_a = if u > a { u } else { (u + a) / 2.0 };
        let r = if self.use_bhargava_recruitment_model {
            recruited_slow_twitch_ratio(m.slow_twitch_ratio, u)
        } else {
            m.slow_twitch_ratio
        };

        let mut am = 0.0;
        if forbid || self.activation_maintenance_rate_on {
            let h = 128.0 * (1.0 - r) + 25.0;
            am = if l_norm <= 1.0 { s * big_a.powf(0.6) * h } else { s * big_a.powf(0.6) * (0.4 * h + 0.6 * h * f_l) };
        }

        let mut sl = 0.0;
        if forbid || self.shortening_rate_on {
            let vmax_ft = m.max_contraction_velocity_per_s;
            let vmax_st = vmax_ft / FAST_TO_SLOW_VMAX_RATIO;
            let alpha_ft = 153.0 / vmax_ft;
            let alpha_st = 100.0 / vmax_st;
            sl = if v_norm <= 0.0 {
                let slow = (-alpha_st * v_norm).min(MAX_SLOW_TWITCH_SHORTENING_RATE_W_PER_KG);
                let fast = alpha_ft * v_norm * (1.0 - r);
                s * big_a.powi(2) * (slow * r - fast)
            } else {
                let c = if self.include_negative_mechanical_work {
                    LENGTHENING_COEFFICIENT_WITH_NEGATIVE_WORK
                } else {
                    LENGTHENING_COEFFICIENT_WITHOUT_NEGATIVE_WORK
                };
                s * big_a * (c * alpha_st * v_norm)
            };
            if l_norm > 1.0 {
                sl *= f_l;
            }
        }

        let mut w = 0.0;
        if forbid || self.mechanical_work_rate_on {
            if self.include_negative_mechanical_work || v <= 0.0 {
                w = -f_act * v;
            }
            w /= m.mass_kg;
        }

        if forbid {
            let before = am + sl + w;
            if before < 0.0 {
                sl -= before;
            }
        }

        let both_heats = self.activation_maintenance_rate_on && self.shortening_rate_on;
        let heat = am + sl;
        let floored = if self.enforce_minimum_heat_rate_per_muscle && heat < MINIMUM_HEAT_RATE_W_PER_KG && both_heats {
            MINIMUM_HEAT_RATE_W_PER_KG
        } else {
            heat
        };
        let on = |flag: bool, v: f64| if flag { v } else { 0.0 };
        let mut e = if both_heats {
            floored
        } else {
            on(self.activation_maintenance_rate_on, am) + on(self.shortening_rate_on, sl)
        };
        e += on(self.mechanical_work_rate_on, w);
        let mass = m.mass_kg;
        MuscleRates {
            activation_maintenance_w: on(self.activation_maintenance_rate_on, am) * mass,
            maintenance_w: 0.0,
            shortening_w: on(self.shortening_rate_on, sl) * mass,
            work_w: on(self.mechanical_work_rate_on, w) * mass,
            minimum_heat_w: on(both_heats, floored - heat) * mass,
            total_w: e * mass,
        }
    }
}
