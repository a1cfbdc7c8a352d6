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
//! ## Layers (data flows one way: each imports only from the ones above it)
//! * numerics: [`math`] (dense kernels, Lyapunov, dual numbers, splines, filter, rng), [`qp`]
//!   (the QP and its back ends);
//! * core types: [`model`] (tree, paths, muscles, limits, loads, actuators), [`control`] (reference,
//!   motion, backstepping);
//! * algorithms: [`static_opt`] (frame and along a motion), [`resolver`] (inner layer),
//!   [`sim`] (closed loop with the plant computed once, loop, trace, observers), [`dynamics`]
//!   (inverse dynamics along a motion);
//! * set-up: [`problem`] (the validated [`Problem`], parts only);
//! * the boundary: [`io`] (every file format: problem JSON, `.osim`, `.mot`/`.sto`/CSV, load
//!   lists, actuator lists and OpenSim actuator files, study files, number formatting, atomic
//!   writes);
//! * run metrics: [`report`]; runs: [`run`] (simulate, compare, static-opt, inspect,
//!   studies, the actuation test); outputs: [`output`] (trajectory CSV, OpenSim files, tables, figures).
//!
//! ## The public API
//! The crate root re-exports what a user needs: [`Problem`] (from a problem file or, through
//! [`import_file`], an OpenSim model), the entry points ([`simulate`], [`compare`],
//! [`static_optimization`], [`inverse_dynamics`], [`joint_reactions_of_static_opt`],
//! [`run_study`]), their settings ([`SimOptions`], [`ResolverKind`], [`MotionStaticOptSettings`],
//! [`StudyFile`]) and their results ([`Simulation`], [`Comparison`], [`MotionStaticOpt`],
//! [`InverseDynamics`], [`StudyReport`], [`RunSummary`]). The modules stay public for the types
//! those items name; their helpers, scratch buffers and numerical kernels are `pub(crate)`.
//!
//! ```
//! use sinew::{simulate, Problem};
//! let p = Problem::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/problems/planar_arm.json")).unwrap();
//! let mut o = p.sim_options();
//! o.t_end_s = 0.05;
//! let run = simulate(&p, &o).unwrap();
//! assert!(run.trace.steps.len() > 10);
//! ```

#![warn(missing_docs)]

// The layers, each importing only from the ones above it (README, "Architecture").
// L0 numerics
pub mod error;
pub mod math;
pub mod qp;
// L1 core types
pub mod control;
pub mod model;
// L2 algorithms
pub mod dynamics;
pub mod resolver;
pub mod sim;
pub mod static_opt;
// L3 set-up
pub mod problem;
// L4 the boundary: every file format
pub mod io;
// L5 run metrics
pub mod report;
// L6 runs
pub mod run;
// L7 outputs
pub mod output;

// The public API. The crate root names what a user needs: loading a problem (a JSON problem
// file or an OpenSim model), the entry points of every command, their settings and their
// results. The modules stay public for the types those items name (a model's muscles, a
// trace's records, a writer's options); their helpers, scratch buffers and numerical kernels
// are `pub(crate)`.

// Loading a problem.
pub use error::{Result, SinewError};
pub use io::osim::{import_file, Import, ImportOptions};
pub use io::problem::ProblemSource;
pub use model::Model;
pub use problem::Problem;
// Entry points.
pub use run::compare::{compare, Comparison, ComparisonRuns};
pub use run::inverse_dynamics::inverse_dynamics;
pub use run::joint_reaction::{joint_reactions_from_table, joint_reactions_of_static_opt};
pub use run::simulate::{simulate, simulate_with};
pub use run::static_opt::static_optimization;
pub use run::study::{run_study, RunConfig, Study, StudyReport};
// Settings.
pub use io::study::{StudyFile, VariantSpec};
pub use resolver::ResolverKind;
pub use sim::{Observer, SimOptions};
pub use static_opt::along::MotionStaticOptSettings;
// Results.
pub use dynamics::InverseDynamics;
pub use report::{summarise, RunSummary};
pub use sim::{Simulation, StepRecord, Trace};
pub use static_opt::along::MotionStaticOpt;

/// The README's code blocks, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
