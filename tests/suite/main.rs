//! sinew's integration tests, one binary: each module is one area (its own doc says what it
//! checks). One binary links once and compiles the shared generic code once, which keeps the
//! test build (and CI) short; the modules that run the `sinew` binary need the `cli` feature,
//! as the binary does. Run one area with `cargo test --test suite MODULE::`.

mod common;

mod actuators;
mod alloc_free;
mod ankle_spring;
#[cfg(feature = "cli")]
mod cli;
#[cfg(feature = "cli")]
mod cli_opensim_users;
#[cfg(feature = "cli")]
mod closed_loop;
mod controller_setup;
mod effort;
mod external_loads;
mod filter_opensim;
mod hardening;
mod integrator;
mod joint_reactions;
mod kernels;
mod limits_report;
mod loads;
#[cfg(feature = "cli")]
mod loads_cli;
mod metabolics;
mod model_physics;
#[cfg(feature = "cli")]
mod motion;
mod motion_alloc;
mod motion_types;
mod muscle_contract_families;
mod muscle_curves;
mod muscle_families;
mod observe_beside;
mod osim_elements;
mod osim_import;
mod osim_reading;
mod path_switches;
mod problem_errors;
mod qp_agreement;
mod qp_resolver;
mod reliability;
#[cfg(feature = "cli")]
mod reliability_cli;
mod run_metabolics;
mod schutte1993;
mod static_opt;
mod static_opt_options;
#[cfg(feature = "cli")]
mod study;
mod study_aggregate;
mod study_exo;
#[cfg(feature = "cli")]
mod study_hardening;
mod study_jobs;
mod tree;
mod walk_closed_loop;
mod wrapping;
