//! Dynamics along a measured motion: inverse dynamics ([`inverse`]) and joint reactions
//! ([`reactions`]). Algorithms on parts (the model, the loads, the motion), never a problem.

pub mod inverse;
pub mod reactions;

pub(crate) use inverse::inverse_dynamics_along;
pub use inverse::InverseDynamics;
pub(crate) use reactions::JointReactions;
pub use reactions::{ReactionRequest, ReactionSolver};
