//! The `authors` curve family: the Hill-type muscle of the authors' group (model-shoulder.md, "Hill-type muscle").
//!
//! State: series-element (tendon) length `S` (m). Contractile-element length
//! `L_CE = L(q) − S`. Input `u = −dL_CE/dt` (m/s, positive when shortening), so
//! `dS/dt = dL/dt + u`.
//!
//! * Series element, quadratic spring reaching `F_max` at strain `ε_max`:
//!   `Φ(S) = k (S − L_slack)²` for `S > L_slack`, else 0, with `k = F_max / (ε_max L_slack)²`.
//! * Active force–length: `f_L(L_CE) = exp(−((L_CE − L_opt)/(w L_opt))²)`, `w = 0.56`.
//! * Force–velocity `g(u)` (Hill shortening, Katz lengthening, `A = 0.25`, `g_max = 1.5`):
//!   `g(u) = A (V_m − u)/(A V_m + u)` for `u ≥ 0`, and
//!   `g(u) = (A V_m (1 − g_max) + g_max (1 + A) u) / (A V_m (1 − g_max) + (1 + A) u)` for `u < 0`.
//! * Optional parallel element (Kistemaker):
//!   `F_PE = F_max ((L_CE − s L_opt)/(w_PE L_opt))²` for `L_CE > s L_opt` (`s = 1.4`, `w_PE = 0.26`).
//! * Force balance `Φ = a F_max f_L g(u) + F_PE`, hence the activation the motion needs:
//!   `a = (Φ − F_PE)/(F_max f_L(L_CE) g(u))`.

use super::HillMuscle;
use serde::{Deserialize, Serialize};

/// Default series-element strain at `F_max` (4 %; model-shoulder.md).
pub const DEFAULT_STRAIN_AT_F_MAX: f64 = 0.04;
/// Default width of the Gaussian force–length curve, in units of `L_opt` (model-shoulder.md).
pub const DEFAULT_FORCE_LENGTH_WIDTH: f64 = 0.56;
/// Default Hill curvature constant `A` of the force–velocity curve (model-shoulder.md).
pub const DEFAULT_FV_SHAPE_A: f64 = 0.25;
/// Default eccentric force plateau `g_max` of the Katz lengthening branch (model-shoulder.md).
pub const DEFAULT_FV_G_MAX: f64 = 1.5;
/// Default maximum shortening velocity, in optimal fibre lengths per second (model-shoulder.md).
pub const DEFAULT_V_MAX_PER_L_OPT: f64 = 10.0;
/// Kistemaker parallel element: onset at this multiple of `L_opt`.
pub const DEFAULT_PE_ONSET: f64 = 1.4;
/// Kistemaker parallel element: width, in units of `L_opt`.
pub const DEFAULT_PE_WIDTH: f64 = 0.26;

/// Kistemaker-form parallel elastic element (off by default, as in the authors' model).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParallelElement {
    /// Onset length as a multiple of `L_opt` (dimensionless, default 1.4).
    pub onset: f64,
    /// Width as a multiple of `L_opt` (dimensionless, default 0.26).
    pub width: f64,
}

impl Default for ParallelElement {
    fn default() -> Self {
        ParallelElement { onset: DEFAULT_PE_ONSET, width: DEFAULT_PE_WIDTH }
    }
}

/// The authors' curve constants (model-shoulder.md), per muscle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AuthorsCurves {
    /// Series-element strain at which its force is `F_max` (dimensionless).
    pub strain_at_f_max: f64,
    /// Gaussian force–length width, in units of `L_opt`.
    pub force_length_width: f64,
    /// Hill constant `A` of the force–velocity curve.
    pub fv_shape_a: f64,
    /// Eccentric plateau `g_max` (> 1).
    pub fv_g_max: f64,
    /// Optional parallel elastic element.
    pub parallel: Option<ParallelElement>,
}

impl Default for AuthorsCurves {
    fn default() -> Self {
        AuthorsCurves {
            strain_at_f_max: DEFAULT_STRAIN_AT_F_MAX,
            force_length_width: DEFAULT_FORCE_LENGTH_WIDTH,
            fv_shape_a: DEFAULT_FV_SHAPE_A,
            fv_g_max: DEFAULT_FV_G_MAX,
            parallel: None,
        }
    }
}

impl AuthorsCurves {
    /// Series-element stiffness `k = F_max/(ε_max L_slack)²` (N/m²).
    pub fn stiffness(&self, m: &HillMuscle) -> f64 {
        let d = self.strain_at_f_max * m.l_slack;
        m.f_max / (d * d)
    }

    /// Series-element force `Φ(S)` (N) at tendon length `s` (m).
    pub fn tendon_force(&self, m: &HillMuscle, s: f64) -> f64 {
        let x = s - m.l_slack;
        if x > 0.0 {
            self.stiffness(m) * x * x
        } else {
            0.0
        }
    }

    /// `Φ′(S) = dΦ/dS` (N/m); zero for a slack tendon.
    pub fn tendon_force_slope(&self, m: &HillMuscle, s: f64) -> f64 {
        let x = s - m.l_slack;
        if x > 0.0 {
            2.0 * self.stiffness(m) * x
        } else {
            0.0
        }
    }

    /// Inverse of the series element: `S = L_slack + √(Φ/k)` (m) for force `phi` (N,
    /// clamped at 0).
    pub fn tendon_length(&self, m: &HillMuscle, phi: f64) -> f64 {
        m.l_slack + (phi.max(0.0) / self.stiffness(m)).sqrt()
    }

    /// Active force–length factor `f_L(L_CE)` (dimensionless, in (0, 1]).
    pub fn force_length(&self, m: &HillMuscle, l_ce: f64) -> f64 {
        let x = (l_ce - m.l_opt) / (self.force_length_width * m.l_opt);
        (-x * x).exp()
    }

    /// Parallel-element force `F_PE(L_CE)` (N); zero when the element is off.
    pub fn parallel_force(&self, m: &HillMuscle, l_ce: f64) -> f64 {
        match self.parallel {
            None => 0.0,
            Some(pe) => {
                let x = (l_ce - pe.onset * m.l_opt) / (pe.width * m.l_opt);
                if x > 0.0 {
                    m.f_max * x * x
                } else {
                    0.0
                }
            }
        }
    }

    /// Force–velocity factor `g(u)` at shortening rate `u` (m/s); strictly decreasing,
    /// `g(0) = 1`, `g(V_m) = 0`, `g → g_max` as `u → −∞`.
    pub fn force_velocity(&self, m: &HillMuscle, u: f64) -> f64 {
        let (a, vm, gm) = (self.fv_shape_a, m.v_max, self.fv_g_max);
        if u >= 0.0 {
            a * (vm - u) / (a * vm + u)
        } else {
            let d = a * vm * (1.0 - gm);
            (d + gm * (1.0 + a) * u) / (d + (1.0 + a) * u)
        }
    }

    /// Inverse force–velocity `g⁻¹(g)` (m/s). Returns `+∞` for `g ≤ −A` (beyond the
    /// shortening branch's asymptote) and `−∞` for `g ≥ g_max`.
    pub fn force_velocity_inverse(&self, m: &HillMuscle, g: f64) -> f64 {
        let (a, vm, gm) = (self.fv_shape_a, m.v_max, self.fv_g_max);
        if g <= -a {
            f64::INFINITY
        } else if g <= 1.0 {
            a * vm * (1.0 - g) / (a + g)
        } else if g < gm {
            a * vm * (1.0 - gm) * (1.0 - g) / ((1.0 + a) * (g - gm))
        } else {
            f64::NEG_INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample() -> HillMuscle {
        HillMuscle {
            f_max: 1000.0,
            l_opt: 0.1,
            l_slack: 0.05,
            v_max: 1.0,
            curves: super::super::Curves::Authors(AuthorsCurves {
                parallel: Some(ParallelElement::default()),
                ..AuthorsCurves::default()
            }),
        }
    }

    #[test]
    fn series_element_reaches_f_max_at_the_given_strain() {
        let m = sample();
        let s = m.l_slack * (1.0 + DEFAULT_STRAIN_AT_F_MAX);
        assert!((m.force(s) - m.f_max).abs() < 1e-9 * m.f_max);
    }

    #[test]
    fn parallel_element_is_zero_below_onset() {
        let m = sample();
        assert_eq!(m.parallel_force(1.39 * m.l_opt), 0.0);
        assert!(m.parallel_force(1.5 * m.l_opt) > 0.0);
    }
}
