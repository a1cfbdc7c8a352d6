//! What a closed loop along a measured motion needs that an open loop does not (spec gait.md
//! §7, issue 35), applied to the file form before the one validation.
//!
//! Static optimisation and inverse dynamics take each frame alone: the coordinates' values,
//! velocities and accelerations, and the loads as measured. The closed loop integrates: its
//! law uses the reference's jerk `q⃛_d` and the known loads' rate `τ̇_ext`, and its plant must
//! be integrated accurately enough that the integration error stays below the tracking the
//! run is asked for. So, for `simulate` along a motion, and only where the user chose nothing:
//!
//! 1. **The coordinates are low-passed** at [`TRACKING_LOWPASS_HZ`] (OpenSim's CMC tool and
//!    GUI default; the brief's 6 Hz). An integrator's output (RRA's kinematics, 19 µs … 1 ms
//!    steps printed to 8 digits) has round-off in its jerk of order `1e-8 / (2e-5 s)³`.
//! 2. **The ExternalLoads' data are low-passed at the same cut-off**: a measured ground
//!    reaction holds impact transients to 300 Hz; their rate enters `Ψ̇` and the muscles would
//!    have to follow it. Filtering both at one cut-off keeps them consistent (the advice of
//!    OpenSim's documentation for inverse dynamics).
//! 3. **For a model read from an `.osim` (no problem file, so no chosen gains)**, tracking
//!    gains: `K_p = ω² I`, `K_d = 2ω I` with ω = [`TRACKING_OMEGA_RAD_S`] and the torque error's
//!    decay `Γ/Λ` = [`TRACKING_TORQUE_ERROR_RATE_PER_S`], and the integrator's tolerances
//!    [`TRACKING_RTOL`], [`TRACKING_ATOL`], [`TRACKING_ATOL_VELOCITY`], and the tension
//!    window's guard band [`TRACKING_WINDOW_MARGIN`] and the effort resolver's time constant
//!    [`TRACKING_EFFORT_TIME_CONSTANT_S`]. The paper's gains
//!    (ω = 2 rad/s) settle a 10° step in 3.5 s; a walk starts on its reference and the loop's
//!    task is disturbance rejection: at a path switch (gait10dof18musc's gastrocnemii, see
//!    [`crate::report::path_switches`]) the torque error jumps and ω = 2 leaves a 1.8° error
//!    that takes seconds to decay. A problem file's own `controller` and `simulation` sections
//!    are the user's choice and are kept.
//!
//! Every choice made here is listed in `summary.json` (`closed_loop`).

use super::{ProblemSource, ReferenceSpec};
use crate::control::PerJoint;
use serde::{Deserialize, Serialize};

/// Default low-pass cut-off of a tracked motion and its loads (Hz): OpenSim's CMC tool's
/// `lowpass_cutoff_frequency` as its GUI proposes it, and the brief's.
pub const TRACKING_LOWPASS_HZ: f64 = 6.0;
/// Natural frequency of the tracking error dynamics (rad/s): `K_p = ω²`, `K_d = 2ω`
/// (critically damped). OpenSim's CMC tracks with `kp = 100`, `kv = 20` (ω = 10) and
/// re-optimises every 10 ms; the backstepping loop has no such reset, and with ω = 20 the
/// walk of gait10dof18musc stays within 0.06° (qp) of its reference across the four path
/// switches (tests/suite/walk_closed_loop.rs).
pub const TRACKING_OMEGA_RAD_S: f64 = 20.0;
/// Decay rate of the torque error `w` (`Γ/Λ`, 1/s): ten times the tracking's ω, the ratio of
/// the paper's defaults (20 1/s for ω = 2).
pub const TRACKING_TORQUE_ERROR_RATE_PER_S: f64 = 200.0;
/// Relative tolerance of `dopri5` for a tracked motion: the integration error then stays an
/// order below the tracking (the walk: RMS 0.010° with qp, 0.002° with effort, against
/// 0.05° asked).
pub const TRACKING_RTOL: f64 = 1e-4;
/// Absolute tolerance on coordinates and tendon lengths (rad or m) for a tracked motion.
pub const TRACKING_ATOL: f64 = 1e-6;
/// Absolute tolerance on coordinate velocities (rad/s or m/s) for a tracked motion.
pub const TRACKING_ATOL_VELOCITY: f64 = 1e-4;
/// The effort resolver's pull toward static optimisation for a tracked motion (s,
/// [`crate::resolver::effort::EffortSettings::time_constant_s`]; the paper's run uses 0.1 s): a
/// stride changes the static-optimisation distribution within tens of ms. On gait10dof18musc's
/// walk the activations are then within RMS 0.046 of static optimisation along the same walk
/// (all muscles, 0.6–1.9 s; 0.11 with 0.1 s).
pub const TRACKING_EFFORT_TIME_CONSTANT_S: f64 = 0.02;
/// The tension window's guard band for a tracked motion
/// ([`crate::model::MuscleLimits::window_margin`]): on gait10dof18musc's walk a band of 0 let
/// the vasti reach `a = −0.0009` and the soleus 50.4 N under its 51.4 N floor; with 2e-3 no
/// muscle leaves its window.
pub const TRACKING_WINDOW_MARGIN: f64 = 2e-3;

/// One setting chosen for the closed loop because the user gave none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopChoice {
    /// The problem file's field it stands for (e.g. `reference.lowpass_hz`).
    pub setting: String,
    /// The value chosen.
    pub value: f64,
    /// Why a closed loop needs it.
    pub reason: String,
}

/// What [`ProblemSource::for_closed_loop`] chose; empty when the user chose everything.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopPreparation {
    /// The choices, in the order applied.
    pub choices: Vec<ClosedLoopChoice>,
}

impl ClosedLoopPreparation {
    /// What a run's summary lists (`closed_loop`): `None` when nothing was chosen.
    pub fn reported(&self) -> Option<ClosedLoopPreparation> {
        (!self.choices.is_empty()).then(|| self.clone())
    }
}

impl ProblemSource {
    /// The source prepared for a closed loop along its motion (module docs): the filter of the
    /// coordinates and of the ExternalLoads where none is given, and for an `.osim` source the
    /// tracking gains and tolerances. A source whose reference is not a motion is returned as
    /// it is.
    pub fn for_closed_loop(mut self) -> (ProblemSource, ClosedLoopPreparation) {
        let mut prep = ClosedLoopPreparation::default();
        let mut choose = |setting: &str, value: f64, reason: &str| {
            prep.choices.push(ClosedLoopChoice { setting: setting.into(), value, reason: reason.into() })
        };
        let ReferenceSpec::Motion { lowpass_hz, .. } = &mut self.file.reference else {
            return (self, prep);
        };
        let cutoff = *lowpass_hz.get_or_insert_with(|| {
            choose(
                "reference.lowpass_hz",
                TRACKING_LOWPASS_HZ,
                "the control law uses the reference's jerk: measured or integrated kinematics are smoothed first",
            );
            TRACKING_LOWPASS_HZ
        });
        if self.file.external_loads.is_some() && self.file.external_loads_lowpass_hz.is_none() {
            self.file.external_loads_lowpass_hz = Some(cutoff);
            choose(
                "external_loads_lowpass_hz",
                cutoff,
                "the control law uses the known loads' rate: the measured loads are filtered at the coordinates' cut-off",
            );
        }
        if is_model(&self) {
            let w = TRACKING_OMEGA_RAD_S;
            let c = &mut self.file.controller;
            c.kp = PerJoint::Uniform(w * w);
            c.kd = PerJoint::Uniform(2.0 * w);
            let lambda = match &c.lambda {
                PerJoint::Uniform(l) => *l,
                PerJoint::Each(_) => crate::control::DEFAULT_LAMBDA,
            };
            c.lambda = PerJoint::Uniform(lambda);
            c.gamma = PerJoint::Uniform(TRACKING_TORQUE_ERROR_RATE_PER_S * lambda);
            let a = &mut self.file.simulation.adaptive;
            a.rtol = TRACKING_RTOL;
            a.atol = TRACKING_ATOL;
            a.atol_velocity = TRACKING_ATOL_VELOCITY;
            let gains = "a model without a problem file: gains for tracking a measured motion, not the paper's step";
            choose("controller.kp", w * w, gains);
            choose("controller.kd", 2.0 * w, gains);
            choose("controller.gamma / controller.lambda", TRACKING_TORQUE_ERROR_RATE_PER_S, gains);
            self.file.resolver.effort.time_constant_s = TRACKING_EFFORT_TIME_CONSTANT_S;
            choose(
                "resolver.effort.time_constant_s",
                TRACKING_EFFORT_TIME_CONSTANT_S,
                "a model without a problem file: the effort resolver follows static optimisation along a stride",
            );
            self.file.resolver.limits.window_margin = TRACKING_WINDOW_MARGIN;
            choose(
                "resolver.limits.window_margin",
                TRACKING_WINDOW_MARGIN,
                "a model without a problem file: a fast motion carries a muscle riding its tension window past the edge",
            );
            let tol = "a model without a problem file: tolerances an order below the tracking asked for";
            choose("simulation.adaptive.rtol", TRACKING_RTOL, tol);
            choose("simulation.adaptive.atol", TRACKING_ATOL, tol);
            choose("simulation.adaptive.atol_velocity", TRACKING_ATOL_VELOCITY, tol);
        }
        (self, prep)
    }
}

/// Whether the source is an OpenSim model converted in memory (no problem file).
fn is_model(source: &ProblemSource) -> bool {
    source.path.extension().is_some_and(|e| e.eq_ignore_ascii_case("osim"))
}
