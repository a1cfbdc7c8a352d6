//! The set-up layer: a validated problem, as parts (the model, the controller, the reference,
//! the resolver's per-muscle data, the loads and the settings), ready for the algorithms.
//!
//! A [`Problem`] holds no file form: the boundary ([`crate::io::problem`]) reads and validates
//! a problem file (or an OpenSim model) into one, and the runs ([`crate::run`]) take its parts
//! to the algorithms ([`crate::sim`], [`crate::static_opt`]), which never see a `Problem`.

use crate::control::{Backstepping, ControllerSettings, Reference};
use crate::math::DVec;
use crate::model::{Actuators, Loads, Model, MuscleLimits};
use crate::resolver::ResolverSettings;
use crate::sim::{ClosedLoop, InitialPosture, SimOptions, SimulationSettings};
use crate::static_opt::StaticOptSettings;
use std::path::PathBuf;

/// A validated problem: the model plus every setting the run needs.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The file it came from (`<memory>` when built in code); names it in errors.
    pub path: PathBuf,
    /// Short name.
    pub name: String,
    /// The model.
    pub model: Model,
    /// Gains as written.
    pub controller_settings: ControllerSettings,
    /// The controller built from them.
    pub controller: Backstepping,
    /// The reference trajectory.
    pub reference: Reference,
    /// Initial posture rule.
    pub initial: InitialPosture,
    /// Resolver settings as written.
    pub resolver: ResolverSettings,
    /// Per-muscle weights `w` (file order).
    pub weights: DVec,
    /// Per-muscle recruitment `c` (file order).
    pub recruitment: DVec,
    /// Per-muscle limits (file order).
    pub limits: Vec<MuscleLimits>,
    /// Integration settings.
    pub simulation: SimulationSettings,
    /// Static-optimisation settings (initial state, reports, effort resolver).
    pub static_opt: StaticOptSettings,
    /// Every file the problem read (the problem file itself, a reference table, load
    /// tables): a study's fingerprint hashes their contents.
    pub inputs: Vec<PathBuf>,
    /// External loads (empty: no machine acts on the body).
    pub loads: Loads,
    /// Actuators other than muscles (empty: muscles only): residuals and reserves in static
    /// optimisation and in the closed loop (their actuations are states); the actuation test
    /// (`model::actuators::undriven_coordinates`) counts them.
    pub actuators: Actuators,
    /// The model's default pose (rad or m, in the order of `q`): each coordinate's `default`
    /// (0 when the file gives none).
    pub default_q: Vec<f64>,
    /// Notes on the set-up for the user (what an ExternalLoads file left out or switched
    /// off), one line each.
    pub notes: Vec<String>,
}

impl Problem {
    /// The run options of the problem file; a run along a motion lasts its window (default the
    /// whole file).
    pub fn sim_options(&self) -> SimOptions {
        SimOptions {
            resolver: self.resolver.kind,
            t_end_s: self.reference.motion().map_or(self.simulation.t_end_s, |m| m.window_length()),
            dt_s: self.simulation.dt_s,
            seed: self.simulation.seed,
            integrator: self.simulation.integrator,
            adaptive: self.simulation.adaptive,
        }
    }

    /// The closed loop of the problem (model, controller, reference, per-muscle data, loads,
    /// actuators),
    /// with the look-ahead from its limits (`resolver.limits.lookahead_s`, default
    /// [`DEFAULT_LOOKAHEAD_S`](crate::model::limits::DEFAULT_LOOKAHEAD_S) = 5 ms).
    pub fn closed_loop(&self) -> ClosedLoop<'_> {
        ClosedLoop {
            model: &self.model,
            controller: &self.controller,
            reference: &self.reference,
            weights: &self.weights,
            recruitment: &self.recruitment,
            limits: &self.limits,
            lookahead_s: self.resolver.limits.lookahead_s.unwrap_or(crate::model::limits::DEFAULT_LOOKAHEAD_S),
            static_opt_cost: self.static_opt.cost,
            loads: &self.loads,
            actuators: &self.actuators,
        }
    }
}
