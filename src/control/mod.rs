//! The outer loop: reference trajectories ([`mod@reference`]) and the backstepping controller
//! ([`backstepping`]).

pub mod backstepping;
pub mod motion;
pub mod reference;

pub(crate) use backstepping::ControlOutput;
pub use backstepping::{Backstepping, PlantState};
pub use motion::Motion;
pub use reference::ReferenceSample;
pub(crate) use reference::{Reference, SplineJoint};

use serde::{Deserialize, Serialize};

/// A per-joint quantity given either as one number for every joint or as a list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value for every joint.
    Uniform(f64),
    /// One value per joint.
    Each(Vec<f64>),
}

impl PerJoint {
    /// The values for `n` joints; `None` if a list has the wrong length.
    pub(crate) fn expand(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            PerJoint::Uniform(x) => Some(vec![*x; n]),
            PerJoint::Each(v) if v.len() == n => Some(v.clone()),
            PerJoint::Each(_) => None,
        }
    }
}

/// Natural frequency of the default error dynamics (rad/s): `K_p = ω² I`, `K_d = 2ω I`
/// (critically damped), which settles a 10° step to within 0.05° in ≈ 3.7 s, the paper's
/// "about 3.5 s" (method.md §2).
pub const DEFAULT_OMEGA_RAD_S: f64 = 2.0;

/// Default `Λ` (diagonal). Only the ratios matter: `Γ/Λ` sets the decay rate of the torque
/// error `w`, and a large `Λ` relative to `P` keeps the coupling `Λ⁻¹BᵀPe` small, so `e`
/// follows its designed critically damped dynamics. With `Λ = 1` the coupling adds damping
/// that slows the final approach on the shoulder (0.09° left at 5 s instead of 0.01°).
pub const DEFAULT_LAMBDA: f64 = 1000.0;
/// Default `Γ` (diagonal): `Γ/Λ = 20 1/s`, ten times faster than the tracking dynamics.
pub const DEFAULT_GAMMA: f64 = 20000.0;

/// Backstepping gains (method.md §2). All must be positive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    /// Position gain `K_p` (diagonal, 1/s²). Default `ω² = 4`.
    pub kp: PerJoint,
    /// Velocity gain `K_d` (diagonal, 1/s). Default `2ω = 4`.
    pub kd: PerJoint,
    /// Position block of `Q` in `AᵀP + PA = −Q` (diagonal, dimensionless weights). Default 1.
    pub q_position: PerJoint,
    /// Velocity block of `Q` (diagonal). Default 1.
    pub q_velocity: PerJoint,
    /// `Λ` in `V = eᵀPe + wᵀΛw` (diagonal, 1/(N·m)² scale). Default [`DEFAULT_LAMBDA`].
    pub lambda: PerJoint,
    /// `Γ` in `V̇ = −eᵀQe − 2wᵀΓw` (diagonal, same units as Λ per second). `Γ/Λ` is the
    /// decay rate of the torque error `w` (1/s). Default [`DEFAULT_GAMMA`].
    pub gamma: PerJoint,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        let w = DEFAULT_OMEGA_RAD_S;
        ControllerSettings {
            kp: PerJoint::Uniform(w * w),
            kd: PerJoint::Uniform(2.0 * w),
            q_position: PerJoint::Uniform(1.0),
            q_velocity: PerJoint::Uniform(1.0),
            lambda: PerJoint::Uniform(DEFAULT_LAMBDA),
            gamma: PerJoint::Uniform(DEFAULT_GAMMA),
        }
    }
}
