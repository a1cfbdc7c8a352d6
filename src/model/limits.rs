//! Physiological limits of a muscle (activation, force, lengthening rate, the tension
//! window's look-ahead), as the problem file states them. The resolvers turn them into box
//! bounds on the rates ([`crate::resolver::bounds`]); static optimisation uses the activation
//! and force bounds.

use super::HillMuscle;
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Default minimum force as a fraction of `F_max`: keeps every muscle pulling and so
/// controllable (method.md §3 suggests 1 %).
pub const DEFAULT_FORCE_MIN_FRAC: f64 = 0.01;
/// Default maximum lengthening rate in `L_opt` per second (the same magnitude as `V_m`).
pub const DEFAULT_LENGTHENING_MAX_PER_L_OPT: f64 = 10.0;
/// Default tension-window look-ahead `h` (s): 5 ms, whatever the integrator and its step.
///
/// A muscle whose rate sits on a window edge follows `Ṡ = (S_edge − S)/h`: a first-order
/// lag of time constant `h`, i.e. an eigenvalue `−1/h` of the closed loop. An explicit
/// Runge–Kutta step must stay within its stability interval on the negative real axis
/// (≈ 3.3 for Dormand–Prince 5(4), 2.8 for RK4; Hairer & Wanner, *Solving ODEs II*, §IV.2),
/// so `h` bounds the step: with `h` = 1 ms (the paper's step, the value before this was a
/// setting) `dopri5` ran the QP at its stability limit, 3.3 ms steps, and its force crept
/// over the window by up to 4e-6 `F_max`. With 5 ms the edge is still approached within
/// tens of ms (faster than a muscle's force rises) and the default QP run needs 3 085
/// evaluations instead of 9 127, within 1.1e-8 rad of RK4 at 0.1 ms with the same `h`
/// and on the window to round-off (`cargo run --release --example bench`).
pub const DEFAULT_LOOKAHEAD_S: f64 = 5e-3;

/// Physiological limits of a muscle. Defaults: `a ∈ [0, 1]`, `Φ ∈ [1 %, 100 %] F_max`,
/// lengthening up to `10 L_opt/s`, look-ahead 5 ms ([`DEFAULT_LOOKAHEAD_S`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MuscleLimits {
    /// Minimum activation (dimensionless).
    pub a_min: f64,
    /// Maximum activation (dimensionless).
    pub a_max: f64,
    /// `Φ_min / F_max`.
    pub force_min_frac: f64,
    /// `Φ_max / F_max`.
    pub force_max_frac: f64,
    /// Maximum lengthening rate `u_len,max` in `L_opt` per second.
    pub lengthening_max_per_l_opt: f64,
    /// Tension-window look-ahead `h` (s); `null` = [`DEFAULT_LOOKAHEAD_S`] (5 ms, whatever
    /// the integrator and its step). Global only (a per-muscle value in
    /// `resolver.muscle_limits` is not allowed).
    pub lookahead_s: Option<f64>,
    /// Guard band of the tension window (dimensionless, default 0): its edges ask for
    /// `[Φ_min + m F_max, Φ_max − m F_max]` and its activation floor for `a_min + m` at the
    /// window's end ([`crate::resolver::bounds`]). The window is a prediction at constant `u`
    /// and `dL/dt`; on a fast motion (a walk: a knee flexing into swing lengthens the vasti ever
    /// faster) a muscle riding an edge passes it by the change within the look-ahead, and
    /// the band absorbs that. Global only, like `lookahead_s`.
    #[serde(skip_serializing_if = "is_zero")]
    pub window_margin: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Largest accepted [`MuscleLimits::window_margin`]: a tenth of the activation range.
pub const MAX_WINDOW_MARGIN: f64 = 0.1;

impl Default for MuscleLimits {
    fn default() -> Self {
        MuscleLimits {
            a_min: 0.0,
            a_max: 1.0,
            force_min_frac: DEFAULT_FORCE_MIN_FRAC,
            force_max_frac: 1.0,
            lengthening_max_per_l_opt: DEFAULT_LENGTHENING_MAX_PER_L_OPT,
            lookahead_s: None,
            window_margin: 0.0,
        }
    }
}

/// A partial [`MuscleLimits`] for one muscle (or `*`, every muscle) in
/// `resolver.muscle_limits`: the fields given replace the global `resolver.limits`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsPatch {
    /// Minimum activation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a_min: Option<f64>,
    /// Maximum activation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a_max: Option<f64>,
    /// `Φ_min / F_max`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_min_frac: Option<f64>,
    /// `Φ_max / F_max`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_max_frac: Option<f64>,
    /// Maximum lengthening rate in `L_opt` per second.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lengthening_max_per_l_opt: Option<f64>,
}

impl LimitsPatch {
    /// `base` with the given fields replaced.
    pub fn apply(&self, base: &MuscleLimits) -> MuscleLimits {
        MuscleLimits {
            a_min: self.a_min.unwrap_or(base.a_min),
            a_max: self.a_max.unwrap_or(base.a_max),
            force_min_frac: self.force_min_frac.unwrap_or(base.force_min_frac),
            force_max_frac: self.force_max_frac.unwrap_or(base.force_max_frac),
            lengthening_max_per_l_opt: self.lengthening_max_per_l_opt.unwrap_or(base.lengthening_max_per_l_opt),
            lookahead_s: base.lookahead_s,
            window_margin: base.window_margin,
        }
    }

    /// `self` with every field given in `over` replaced by `over`'s.
    pub(crate) fn overlay(&self, over: &LimitsPatch) -> LimitsPatch {
        LimitsPatch {
            a_min: over.a_min.or(self.a_min),
            a_max: over.a_max.or(self.a_max),
            force_min_frac: over.force_min_frac.or(self.force_min_frac),
            force_max_frac: over.force_max_frac.or(self.force_max_frac),
            lengthening_max_per_l_opt: over.lengthening_max_per_l_opt.or(self.lengthening_max_per_l_opt),
        }
    }
}

impl MuscleLimits {
    /// `Φ_min` (N) for this muscle.
    pub fn force_min(&self, h: &HillMuscle) -> f64 {
        self.force_min_frac * h.f_max
    }
    /// `Φ_max` (N) for this muscle.
    pub fn force_max(&self, h: &HillMuscle) -> f64 {
        self.force_max_frac * h.f_max
    }

    /// Check the rules: `0 ≤ a_min < a_max`, `0 ≤ force_min_frac < force_max_frac`, a
    /// positive lengthening rate and look-ahead. Errors give the field (relative to this
    /// struct) and the reason.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(self.a_min.is_finite() && self.a_max.is_finite() && 0.0 <= self.a_min && self.a_min < self.a_max) {
            let field = if !(self.a_min.is_finite() && self.a_min >= 0.0) { "a_min" } else { "a_max" };
            return Err(FieldError::new(
                field,
                format!("need 0 ≤ a_min < a_max, got a_min = {}, a_max = {}", self.a_min, self.a_max),
            ));
        }
        if !(self.force_min_frac.is_finite()
            && self.force_max_frac.is_finite()
            && 0.0 <= self.force_min_frac
            && self.force_min_frac < self.force_max_frac)
        {
            let field = if !(self.force_min_frac.is_finite() && self.force_min_frac >= 0.0) {
                "force_min_frac"
            } else {
                "force_max_frac"
            };
            return Err(FieldError::new(
                field,
                format!(
                    "need 0 ≤ force_min_frac < force_max_frac, got {} and {}",
                    self.force_min_frac, self.force_max_frac
                ),
            ));
        }
        if !(self.lengthening_max_per_l_opt.is_finite() && self.lengthening_max_per_l_opt > 0.0) {
            return Err(FieldError::new(
                "lengthening_max_per_l_opt",
                format!("must be positive and finite, got {}", self.lengthening_max_per_l_opt),
            ));
        }
        if let Some(h) = self.lookahead_s {
            if !(h.is_finite() && h > 0.0) {
                return Err(FieldError::new("lookahead_s", format!("must be positive and finite, got {h}")));
            }
        }
        if !(self.window_margin.is_finite() && (0.0..=MAX_WINDOW_MARGIN).contains(&self.window_margin)) {
            return Err(FieldError::new(
                "window_margin",
                format!("must be in [0, {MAX_WINDOW_MARGIN}], got {}", self.window_margin),
            ));
        }
        Ok(())
    }
}
