//! # sinew — backstepping control of muscle-driven musculoskeletal models
//!
//! sinew makes a model with more muscles than joints follow a desired motion and reports
//! which muscles did the work. It implements, and extends, De las Casas & Richter,
//! *Backstepping Control of Muscle Driven Systems with Redundancy Resolution*.
//!
//! ## The plant (SI units: m, s, N, rad)
//! * Linkage: `M(q) q̈ + c(q, q̇) + g(q) = τ`, `τ = R(q)ᵀ Φ`, moment arms `R = −∂L/∂q` (m × n).
//! * Muscles (Hill type, [`model::muscle`]): tendon length `S`, force `Φ(S)`, input
//!   `u = −dL_CE/dt` (m/s), `Ṡ = dL/dt + u`.
//!
//! ## Outer loop ([`control::backstepping`])
//! `e = (q − q_d, q̇ − q̇_d)`, `Ψ = M a + c + g` with `a = q̈_d − K_d ė − K_p e`,
//! `w = τ − Ψ`, `V = eᵀPe + wᵀΛw` (`AᵀP + PA = −Q`) and the required torque rate
//! `ζ̇_req = Ψ̇ − Λ⁻¹(Γw + BᵀPe)`, which gives `V̇ = −eᵀQe − 2wᵀΓw < 0`.
//!
//! ## Inner layer ([`resolver`])
//! `B_S u = b`, `B_S = Rᵀ diag(Φ′)`, `b = ζ̇_req − ṘᵀΦ − B_S dL/dt`, resolved by
//! * the (weighted) pseudoinverse `u = W⁻¹B_Sᵀ(B_S W⁻¹ B_Sᵀ)⁻¹ b` ([`resolver::pinv`]), or
//! * the QP `min ½uᵀWu − cᵀu  s.t.  B_S u = b,  lo ≤ u ≤ hi` with activation, rate and
//!   tension bounds, solved by clarabel ([`resolver::qp`]).
//!
//! ## Layout
//! [`problem`] (file format → validated [`Problem`]), [`model`] (physics), [`control`]
//! (reference + backstepping), [`resolver`] (inner layer), [`qp`] (QP back ends), [`sim`]
//! (initial state, loop, trace), [`report`] (summary metrics), [`inspect`] (model quantities at
//! one state), [`plot`] (PNG figures).
//!
//! ```
//! use sinew::{Problem, sim::{simulate, SimOptions}};
//! let p = Problem::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/problems/planar_arm.json")).unwrap();
//! let mut o = SimOptions::from_problem(&p);
//! o.t_end_s = 0.05;
//! let run = simulate(&p, &o).unwrap();
//! assert!(run.trace.steps.len() > 10);
//! ```

#![warn(missing_docs)]

pub mod compare;
pub mod control;
pub mod error;
#[cfg(feature = "plots")]
pub mod figures;
pub mod inspect;
pub mod loads;
pub mod math;
pub mod model;
pub mod motion;
pub mod numfmt;
pub mod osim;
pub mod output;
#[cfg(feature = "plots")]
pub mod plot;
pub mod problem;
pub mod qp;
pub mod report;
pub mod resolver;
pub mod sim;
pub mod static_opt;
pub mod study;

pub use error::{Result, SinewError};

/// The key that stands for every muscle in per-muscle maps (weights, recruitment, limits,
/// study capacities); a named entry overrides it. No muscle may be called `*`.
pub const ALL_MUSCLES: &str = "*";
pub use model::Model;
pub use problem::Problem;
pub use resolver::ResolverKind;

/// The README's code blocks, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
