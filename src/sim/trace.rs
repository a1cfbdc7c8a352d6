//! The per-step record of a simulation (method.md §5), the run statistics and the trace
//! kept in memory (data only; `trajectory.csv` is written by [`crate::output::trajectory`]).

use crate::math::DVec;
use crate::resolver::ResolveStatus;

/// What is recorded at the start of each step (the first right-hand-side evaluation), and
/// once more at `t_end`. `clone_from` copies into the record's own vectors where their
/// lengths match (a recycled record of the same run: no allocation).
#[derive(Debug)]
pub struct StepRecord {
    /// Record number (0 at `t = 0`, one per `dt_s`).
    pub index: usize,
    /// Whether the record comes from an evaluation at its state (every record of a
    /// fixed-step run, the step ends of `dopri5`) rather than from the dense output (its
    /// resolver outputs then interpolated between the step's ends).
    pub evaluated: bool,
    /// Time (s).
    pub t: f64,
    /// Joint angles (rad).
    pub q: DVec,
    /// Joint velocities (rad/s).
    pub qd: DVec,
    /// Reference angles (rad).
    pub q_ref: DVec,
    /// Tendon lengths (m).
    pub s: DVec,
    /// Muscle forces (N).
    pub phi: DVec,
    /// CE shortening rates (m/s).
    pub u: DVec,
    /// Estimated activations `a = (Φ − F_PE)/(F_max f_L g(u))`.
    pub activation: DVec,
    /// Lyapunov function `V`.
    pub v: f64,
    /// Design `V̇ = −eᵀQe − 2wᵀΓw`.
    pub v_rate_design: f64,
    /// Actual `V̇` from the delivered torque rate.
    pub v_rate_actual: f64,
    /// `‖ζ̇ − ζ̇_req‖` (N·m/s).
    pub zeta_rate_error: f64,
    /// Resolver outcome.
    pub status: ResolveStatus,
    /// `‖B_S u − b‖` (N·m/s).
    pub residual: f64,
    /// Solve time of this evaluation (µs).
    pub solve_us: f64,
    /// `‖(Φ − Φ_SO)/F_max‖₂`: distance of the forces from static optimisation at this
    /// posture, torque `RᵀΦ` and contractile lengths (NaN when that is infeasible, and on the
    /// records nobody asked it for: [`crate::report::so_distance::SoDistance`] computes it).
    pub so_distance: f64,
    /// The activations static optimisation gives at that record (its `activation` cost, at
    /// rest as OpenSim's), where [`crate::report::so_distance::SoDistance`] computed them;
    /// empty elsewhere.
    pub so_activation: DVec,
    /// External loads, one value per `load_<name>_…` column (`model::loads::Loads::column_names`).
    pub loads: Vec<f64>,
    /// The actuators' actuations `f` (N·m or N; empty without actuators).
    pub actuator_force: DVec,
    /// Their rates `ḟ` (N·m/s or N/s).
    pub actuator_rate: DVec,
    /// With actuators, the muscles' generalized force `RᵀΦ` (N·m or N per coordinate; empty
    /// without actuators): the reports' shares.
    pub muscle_torque: DVec,
}

impl Clone for StepRecord {
    fn clone(&self) -> Self {
        let mut r = StepRecord::zeros(0, 0);
        r.clone_from(self);
        r
    }

    /// `self` becomes a copy of `source`, into `self`'s own vectors where their lengths match
    /// (the records handed from the loop to its observers, the summary's and the figures'
    /// last record: no allocation per record; a derived `clone_from` allocates every vector
    /// anew). Every field is named, so a new one cannot be forgotten.
    fn clone_from(&mut self, source: &Self) {
        fn copy_vec(d: &mut DVec, s: &DVec) {
            if d.len() == s.len() {
                d.copy_from(s);
            } else {
                *d = s.clone();
            }
        }
        let StepRecord {
            index,
            evaluated,
            t,
            q,
            qd,
            q_ref,
            s,
            phi,
            u,
            activation,
            v,
            v_rate_design,
            v_rate_actual,
            zeta_rate_error,
            status,
            residual,
            solve_us,
            so_distance,
            so_activation,
            loads,
            actuator_force,
            actuator_rate,
            muscle_torque,
        } = source;
        (self.index, self.evaluated, self.t) = (*index, *evaluated, *t);
        for (d, s) in [
            (&mut self.q, q),
            (&mut self.qd, qd),
            (&mut self.q_ref, q_ref),
            (&mut self.s, s),
            (&mut self.phi, phi),
            (&mut self.u, u),
            (&mut self.activation, activation),
            (&mut self.so_activation, so_activation),
            (&mut self.actuator_force, actuator_force),
            (&mut self.actuator_rate, actuator_rate),
            (&mut self.muscle_torque, muscle_torque),
        ] {
            copy_vec(d, s);
        }
        (self.v, self.v_rate_design, self.v_rate_actual, self.zeta_rate_error) =
            (*v, *v_rate_design, *v_rate_actual, *zeta_rate_error);
        if self.status != *status {
            self.status.clone_from(status);
        }
        (self.residual, self.solve_us, self.so_distance) = (*residual, *solve_us, *so_distance);
        self.loads.clone_from(loads);
    }
}

impl StepRecord {
    /// A zeroed record for `n` coordinates and `m` muscles (a reused buffer).
    pub fn zeros(n: usize, m: usize) -> Self {
        StepRecord {
            index: 0,
            evaluated: false,
            t: 0.0,
            q: DVec::zeros(n),
            qd: DVec::zeros(n),
            q_ref: DVec::zeros(n),
            s: DVec::zeros(m),
            phi: DVec::zeros(m),
            u: DVec::zeros(m),
            activation: DVec::zeros(m),
            v: 0.0,
            v_rate_design: 0.0,
            v_rate_actual: 0.0,
            zeta_rate_error: 0.0,
            status: ResolveStatus::Solved,
            residual: 0.0,
            solve_us: 0.0,
            so_distance: 0.0,
            so_activation: DVec::zeros(0),
            loads: Vec::new(),
            actuator_force: DVec::zeros(0),
            actuator_rate: DVec::zeros(0),
            muscle_torque: DVec::zeros(0),
        }
    }

    /// A zeroed record for `n` coordinates, `m` muscles and `k` actuators.
    pub fn sized(n: usize, m: usize, k: usize) -> Self {
        let t = if k > 0 { n } else { 0 };
        StepRecord {
            actuator_force: DVec::zeros(k),
            actuator_rate: DVec::zeros(k),
            muscle_torque: DVec::zeros(t),
            ..Self::zeros(n, m)
        }
    }
}

/// Statistics over *every* resolver evaluation (4 per RK4 step, 6 per Dormand–Prince step
/// tried), not only recorded ones, and the steps of the integrator.
#[derive(Clone, Debug, Default)]
pub struct EvalStats {
    /// Number of evaluations.
    pub evaluations: usize,
    /// Sum of solve times (µs).
    pub total_solve_us: f64,
    /// Largest solve time (µs).
    pub max_solve_us: f64,
    /// Evaluations flagged saturated.
    pub saturated: usize,
    /// Evaluations whose solver failed.
    pub failed: usize,
    /// Sum of solver iterations.
    pub iterations: usize,
    /// Evaluations whose static-optimisation target was infeasible (`effort` resolver).
    pub infeasible_targets: usize,
    /// Accepted integration steps.
    pub steps: usize,
    /// Steps rejected by the error test of `dopri5` (and tried again with a smaller step).
    pub rejected_steps: usize,
    /// `dopri5` steps accepted at the smallest step `min_step_s` although they failed the
    /// error test (kinks of the right-hand side: QP active-set changes, wrap contacts).
    pub floor_steps: usize,
    /// Evaluations made only for records (`dopri5` with `record_outputs: evaluated`; not
    /// counted in `evaluations`).
    pub record_evaluations: usize,
}

impl EvalStats {
    /// Account one evaluation.
    pub fn add(&mut self, status: &ResolveStatus, solve_us: f64, iterations: usize) {
        self.evaluations += 1;
        self.total_solve_us += solve_us;
        self.max_solve_us = self.max_solve_us.max(solve_us);
        self.iterations += iterations;
        match status {
            ResolveStatus::Solved => {}
            ResolveStatus::Saturated => self.saturated += 1,
            ResolveStatus::Failed(_) => self.failed += 1,
        }
    }
}

/// The recorded run.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Joint names (CSV headers).
    pub joint_names: Vec<String>,
    /// What each coordinate measures (its units in the CSV headers).
    pub joint_motion_types: Vec<crate::model::MotionType>,
    /// Muscle names (CSV headers).
    pub muscle_names: Vec<String>,
    /// External-load columns (CSV headers, after the others).
    pub load_columns: Vec<String>,
    /// Actuator columns (CSV headers, after the loads'; `model::Actuators::column_names`).
    pub actuator_columns: Vec<String>,
    /// One record per step plus the final state.
    pub steps: Vec<StepRecord>,
    /// Statistics over all evaluations.
    pub stats: EvalStats,
}
