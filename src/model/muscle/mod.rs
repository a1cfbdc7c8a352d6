//! The muscle contract: everything the controller, the bounds, the initial state and the
//! reports need of a musculotendon unit, as one API on [`HillMuscle`], whatever its curve
//! family.
//!
//! ## Variables (SI)
//! * `S` — tendon (series-element) length (m), the muscle's state;
//! * `x = L_MT − S` — the contractile element's length *along the line of action* (m): the
//!   fibre length itself when the family has no pennation, `L_M cos α` otherwise;
//! * `u = −dx/dt` — the shortening rate along the line (m/s, positive when shortening), the
//!   control input: `Ṡ = dL_MT/dt + u`;
//! * `Φ(S)` — tendon force (N), `Φ′(S)` its slope (N/m), `Φ⁻¹` its inverse;
//! * `f_L`, `F_PE`, `f_V` — active force–length factor, passive fibre force (N) and
//!   force–velocity factor at the state.
//!
//! The fibre's force balance `Φ = (a F_max f_L f_V + F_PE) cos α` gives the activation the
//! motion needs, `a = (Φ / cos α − F_PE) / (F_max f_L f_V) = z / f_V` with the isometric
//! normalised force `z` ([`HillMuscle::normalised_active_force`]).
//!
//! A family is chosen by data ([`CurveFamily`], the `model` field of the problem file); its
//! equations live in its own file ([`authors`]). Adding a family means one variant of
//! [`Curves`] and one arm in each `match` below; callers never change.

pub mod authors;

pub use authors::{AuthorsCurves, ParallelElement};
use serde::{Deserialize, Serialize};

/// Which curve family a muscle uses (`muscle_defaults.model`, `muscles[].model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CurveFamily {
    /// The authors' group's curves (model-shoulder.md): quadratic tendon, Gaussian
    /// force–length, Hill/Katz force–velocity, optional Kistemaker parallel element; no
    /// pennation. The paper's experiment.
    #[default]
    Authors,
}

impl CurveFamily {
    /// Name as written in problem files.
    pub fn name(self) -> &'static str {
        match self {
            CurveFamily::Authors => "authors",
        }
    }
}

/// The curves and curve constants of one muscle, by family.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Curves {
    /// See [`authors`].
    Authors(AuthorsCurves),
}

/// One musculotendon unit: its parameters and curves. All callers use its methods (the
/// contract), never the family's formulas.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HillMuscle {
    /// Maximum isometric force `F_max` (N).
    pub f_max: f64,
    /// Optimal fibre length `L_opt` (m).
    pub l_opt: f64,
    /// Tendon slack length `L_slack` (m).
    pub l_slack: f64,
    /// Maximum shortening velocity `V_m` (m/s).
    pub v_max: f64,
    /// The curve family and its constants.
    pub curves: Curves,
}

impl HillMuscle {
    /// The family.
    pub fn family(&self) -> CurveFamily {
        match self.curves {
            Curves::Authors(_) => CurveFamily::Authors,
        }
    }

    /// The `authors` family's constants, if this muscle uses that family.
    pub fn authors(&self) -> Option<&AuthorsCurves> {
        match &self.curves {
            Curves::Authors(c) => Some(c),
        }
    }

    /// Tendon force `Φ(S)` (N) at tendon length `s` (m).
    pub fn force(&self, s: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.tendon_force(self, s),
        }
    }

    /// `Φ′(S) = dΦ/dS` (N/m); zero for a slack tendon.
    pub fn force_slope(&self, s: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.tendon_force_slope(self, s),
        }
    }

    /// Inverse tendon curve: the tendon length (m) at which the force is `phi` (N, clamped
    /// at 0).
    pub fn tendon_length(&self, phi: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.tendon_length(self, phi),
        }
    }

    /// Active force–length factor `f_L` (dimensionless, in (0, 1]) at contractile length `x`
    /// along the line (m).
    pub fn force_length(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.force_length(self, x),
        }
    }

    /// Passive fibre force `F_PE` (N) at contractile length `x` (m); zero when the family's
    /// parallel element is off.
    pub fn parallel_force(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.parallel_force(self, x),
        }
    }

    /// `cos α` of the fibre at contractile length `x` (1 without pennation).
    pub fn cos_pennation(&self, _x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => 1.0,
        }
    }

    /// Force–velocity factor `f_V` at shortening rate `u` (m/s) and contractile length `x`
    /// (m): strictly decreasing in `u`, `f_V(0) = 1`, zero at the maximum shortening rate.
    pub fn force_velocity(&self, u: f64, _x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.force_velocity(self, u),
        }
    }

    /// Inverse force–velocity: the shortening rate `u` (m/s) at which `f_V = g` at
    /// contractile length `x`; `+∞` beyond the shortening branch, `−∞` at or above the
    /// eccentric plateau ([`HillMuscle::max_eccentric_factor`]).
    pub fn force_velocity_inverse(&self, g: f64, _x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.force_velocity_inverse(self, g),
        }
    }

    /// The plateau `f_V → g_max` of fast lengthening (dimensionless, > 1).
    pub fn max_eccentric_factor(&self) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.fv_g_max,
        }
    }

    /// The largest shortening rate along the line (m/s) at contractile length `x`: where
    /// `f_V` reaches 0.
    pub fn max_shortening_rate(&self, _x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => self.v_max,
        }
    }

    /// The family's floor on activation (OpenSim's `minimum_activation`; 0 for `authors`).
    pub fn minimum_activation(&self) -> f64 {
        match &self.curves {
            Curves::Authors(_) => 0.0,
        }
    }

    /// The isometric-normalised force `z = (Φ/cos α − F_PE)/(F_max f_L)` at contractile
    /// length `x`, so that `a = z / f_V(u)`.
    pub fn normalised_active_force(&self, phi: f64, x: f64) -> f64 {
        (phi / self.cos_pennation(x) - self.parallel_force(x)) / (self.f_max * self.force_length(x))
    }

    /// The activation needed to produce tendon force `phi` (N) at contractile length `x` (m)
    /// while shortening at `u` (m/s): `a = (Φ/cos α − F_PE)/(F_max f_L f_V)`.
    pub fn activation(&self, phi: f64, x: f64, u: f64) -> f64 {
        (phi / self.cos_pennation(x) - self.parallel_force(x))
            / (self.f_max * self.force_length(x) * self.force_velocity(u, x))
    }

    /// The largest tendon force (N) the muscle holds at rest (`u = 0`) at contractile length
    /// `x` with activation `a_max`: `(a_max F_max f_L + F_PE) cos α`.
    pub fn force_cap(&self, x: f64, a_max: f64) -> f64 {
        (a_max * self.f_max * self.force_length(x) + self.parallel_force(x)) * self.cos_pennation(x)
    }

    /// This muscle with its capacity scaled by `s`: `F_max ← s F_max` (a weakened or injured
    /// muscle; the normalised curves are unchanged, so the tendon reaches the smaller `F_max`
    /// at the same strain).
    pub fn with_capacity(&self, s: f64) -> HillMuscle {
        HillMuscle { f_max: self.f_max * s, ..self.clone() }
    }
}
