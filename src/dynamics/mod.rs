//! Dynamics along a measured motion: inverse dynamics now ([`inverse`]); joint reactions
//! will join it. Algorithms on parts (the model, the loads, the motion), never a problem.

pub mod inverse;

pub use inverse::{inverse_dynamics_along, InverseDynamics, InverseDynamicsSolver};
