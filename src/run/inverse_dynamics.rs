//! Inverse dynamics along a problem's motion reference, as OpenSim's InverseDynamicsTool
//! (the algorithm is [`crate::dynamics::inverse`]).

use crate::dynamics::{inverse_dynamics_along, InverseDynamics};
use crate::error::{Result, SinewError};
use crate::problem::Problem;

/// Inverse dynamics at every frame of `p`'s motion reference under the problem's loads (its
/// `loads` and ExternalLoads); an error when the reference is not a motion.
pub fn inverse_dynamics(p: &Problem) -> Result<InverseDynamics> {
    let Some(m) = p.reference.motion() else {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "reference".into(),
            reason: "is not a motion: inverse dynamics runs along a measured motion (give one with --motion)".into(),
        });
    };
    Ok(inverse_dynamics_along(&p.model, &p.loads, m))
}
