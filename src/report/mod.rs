//! Run summaries (method.md §6; the `summary.json` of interfaces.md).
//!
//! Everything here is computed from a finished [`Simulation`]; nothing is hard-coded.

pub mod actuators;
pub mod inverse_dynamics;
pub mod joint_reactions;
pub mod loads;
pub mod metabolics;
pub mod path_switches;
pub mod so_distance;
pub mod static_opt;

use crate::math::DVec;
use crate::model::MotionType;
use crate::problem::Problem;
use crate::sim::{static_optimisation, Observer, SimOptions, Simulation, StepRecord};
use serde::{Deserialize, Serialize};

/// Tolerance of the settling criterion (deg): every joint within this of the target, and
/// staying there (method.md §6).
pub const SETTLING_TOLERANCE_DEG: f64 = 1.0;
/// Tolerance of the settling criterion for a translational coordinate (m): 1 mm, which
/// changes a muscle's length about as much as 1° does at a 5 cm moment arm.
pub const SETTLING_TOLERANCE_M: f64 = 1e-3;
/// A muscle counts as slack when its force drops below this fraction of `F_max`.
pub const SLACK_FORCE_FRAC: f64 = 1e-6;
/// The one tolerance of every limit check (the per-muscle times, the `violations` step
/// counts and the warnings they feed): a muscle breaks an activation limit when it is more
/// than this beyond it, and a force limit when it is more than this times `F_max` beyond
/// it. A muscle the QP holds on its bound sits there to round-off, not beyond it.
pub const LIMIT_TOLERANCE: f64 = 1e-6;

/// Tracking metrics. Errors are in each coordinate's display unit ([`MotionType`]): the
/// `_deg` metrics cover the rotational coordinates (degrees; a coupled coordinate, rare,
/// counts there in its own value) and the `_m` ones the translational coordinates (metres),
/// which a model without translations does not have.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Tracking {
    /// RMS of `q − q_d` over all recorded steps and the rotational joints (deg; 0 without any).
    pub rms_error_deg: f64,
    /// Largest rotational joint error `|q − q_d|` at `t_end` (deg).
    pub final_error_deg: f64,
    /// First time after which every joint stays within 1° (1 mm for a translation) of the
    /// target (s); `null` if never.
    pub settling_time_s: Option<f64>,
    /// Per-joint error at `t_end` (deg; m for a translational coordinate).
    pub final_error_per_joint_deg: Vec<f64>,
    /// Largest rotational joint error over the run (deg).
    pub max_error_deg: f64,
    /// RMS of `q − q_d` over all recorded steps and the translational coordinates (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_error_m: Option<f64>,
    /// Largest translational error at `t_end` (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_error_m: Option<f64>,
    /// Largest translational error over the run (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_error_m: Option<f64>,
    /// Per coordinate (model order, named by `coordinates`): the RMS of `q − q_d` over the
    /// recorded steps, in the coordinate's display unit (deg; m for a translation), as
    /// OpenSim's CMC `pErr` per column.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rms_error_per_coordinate: Vec<f64>,
    /// Per coordinate: the largest `|q − q_d|` over the run (deg; m for a translation).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub max_error_per_coordinate: Vec<f64>,
    /// The coordinates' names, in the order of the per-coordinate lists.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub coordinates: Vec<String>,
}

/// Lyapunov metrics.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Lyapunov {
    /// `V(0)`.
    pub v0: f64,
    /// `V(t_end)`.
    pub v_end: f64,
    /// Fraction of recorded steps with actual `V̇ > 0`.
    pub frac_vdot_positive: f64,
    /// Largest `‖ζ̇ − ζ̇_req‖` (N·m/s).
    pub max_zeta_rate_error: f64,
    /// Largest relative gap `|V̇_actual − V̇_design| / max(|V̇_design|, tiny)` over steps whose
    /// evaluation was solved.
    pub max_vdot_rel_gap_solved: f64,
}

/// Resolver statistics over every evaluation.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ResolverStats {
    /// Right-hand-side evaluations (4 per RK4 step plus the final one; 6 per `dopri5` step
    /// tried plus the first).
    pub evaluations: usize,
    /// Mean solve time (µs).
    pub mean_solve_us: f64,
    /// Largest solve time (µs).
    pub max_solve_us: f64,
    /// Evaluations flagged saturated.
    pub saturated: usize,
    /// Evaluations whose solver failed.
    pub failed: usize,
    /// Mean solver iterations per evaluation.
    pub mean_iterations: f64,
    /// Evaluations whose static-optimisation target was infeasible (the `effort` resolver
    /// kept its previous target; 0 for the others).
    #[serde(default)]
    pub infeasible_targets: usize,
    /// Accepted integration steps.
    #[serde(default)]
    pub steps: usize,
    /// Steps of `dopri5` rejected by its error test (tried again with a smaller step).
    #[serde(default)]
    pub rejected_steps: usize,
    /// Steps of `dopri5` accepted at its smallest step although they failed the error test.
    #[serde(default)]
    pub floor_steps: usize,
}

/// Per-muscle metrics.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MuscleSummary {
    /// Name.
    pub name: String,
    /// Mean rate `u` (m/s).
    pub mean_rate: f64,
    /// RMS rate (m/s).
    pub rms_rate: f64,
    /// Peak `|u|` (m/s).
    pub peak_rate: f64,
    /// Rate at `t_end` (m/s).
    pub final_rate: f64,
    /// Peak force (N).
    pub peak_force_n: f64,
    /// Force at `t_end` (N).
    pub final_force_n: f64,
    /// Force at `t_end` / `F_max`.
    pub final_force_frac: f64,
    /// Peak estimated activation.
    pub peak_activation: f64,
    /// Estimated activation at `t_end`.
    pub final_activation: f64,
    /// Time with activation outside `[0, 1]` (s).
    pub time_activation_outside_unit_s: f64,
    /// Time with force below the QP's `Φ_min` (−1e-6 F_max, [`LIMIT_TOLERANCE`]) (s).
    pub time_below_force_min_s: f64,
    /// Time with activation above `a_max` (+1e-6) (s).
    #[serde(default)]
    pub time_above_a_max_s: f64,
    /// Time with activation below `a_min` (−1e-6) (s).
    #[serde(default)]
    pub time_below_a_min_s: f64,
    /// Time with force above `Φ_max` (+1e-6 F_max) (s).
    #[serde(default)]
    pub time_above_force_max_s: f64,
    /// First time the force fell below `1e-6 F_max` (slack), if ever (s).
    pub slack_onset_s: Option<f64>,
    /// `∫|u|dt / Σ_j ∫|u_j|dt`.
    pub effort_share: f64,
    /// `a_i(t_end) / Σ_j a_j(t_end)`.
    pub final_activation_share: f64,
    /// Force from static optimisation at the final posture (N), for comparison.
    pub static_opt_force_n: Option<f64>,
    /// The same divided by `F_max`.
    pub static_opt_force_frac: Option<f64>,
}

/// How the load is spread across muscles.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Distribution {
    /// Normalised Shannon entropy of the final activation shares (1 = perfectly even).
    pub activation_share_entropy: f64,
    /// Gini coefficient of the final activation shares (0 = even, → 1 = one muscle).
    pub activation_share_gini: f64,
    /// Normalised entropy of the effort shares.
    pub effort_share_entropy: f64,
    /// `‖(Φ_end − Φ_SO)/F_max‖₂`: distance of the final forces from static optimisation at
    /// the final posture (`null` when static optimisation fails there).
    pub force_distance_from_static_opt: Option<f64>,
}

/// Physiological-limit violations (the limits the QP enforces), counted over recorded steps.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Violations {
    /// Steps where some muscle has `a > a_max` (+1e-6).
    pub steps_activation_above_max: usize,
    /// Steps where some muscle has `a < a_min` (−1e-6).
    pub steps_activation_below_min: usize,
    /// Steps where some muscle has `Φ < Φ_min` (−1e-6 F_max).
    pub steps_force_below_min: usize,
    /// Steps where some muscle has `Φ > Φ_max` (+1e-6 F_max).
    pub steps_force_above_max: usize,
    /// Recorded steps.
    pub steps: usize,
}

/// Where the wall time of one command went (s): `summary.json`'s `wall_split_s`, filled in by
/// the command line (the parts after the computation are not the library's). The parts add up
/// to `total`; the flushes to disk run beside the other parts and count only where the command
/// waited for them.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct WallSplit {
    /// Reading and checking the inputs and everything else before the computation (for a run:
    /// the initial state and, with unknown point loads, the nominal run).
    pub setup: f64,
    /// The computation: the simulation loop without its recording, or the frames of static
    /// optimisation.
    pub compute: f64,
    /// Recording during the loop: `trajectory.csv` and OpenSim rows, this summary, `so_distance`.
    pub recording: f64,
    /// Writing the files after the computation (tables, JSON; handed to the operating system),
    /// and for a run waiting for the threads that format its streamed files to finish.
    pub writing: f64,
    /// Drawing and encoding the figures: the time they added after the files were written
    /// (`static-opt` draws half of its figure beside the writing, on a thread of its own).
    pub figures: f64,
    /// Waiting for the flushes to disk still running when everything else was done.
    pub flush_wait: f64,
    /// The command, from its start to this summary.
    pub total: f64,
}

/// The summary of one run (`summary.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunSummary {
    /// Problem name.
    pub problem: String,
    /// Resolver name.
    pub resolver: String,
    /// Duration (s).
    pub t_end: f64,
    /// Step (s).
    pub dt: f64,
    /// Seed.
    pub seed: u64,
    /// Initial posture (deg; m for a translational coordinate, as in an OpenSim file
    /// `inDegrees=yes`).
    pub initial_q_deg: Vec<f64>,
    /// Target posture (deg; m for a translational coordinate).
    pub target_q_deg: Vec<f64>,
    /// What each coordinate measures (the units of the per-coordinate values above); left
    /// out when every coordinate is rotational.
    #[serde(default, skip_serializing_if = "all_rotational")]
    pub motion_types: Vec<MotionType>,
    /// Tracking.
    pub tracking: Tracking,
    /// Lyapunov.
    pub lyapunov: Lyapunov,
    /// Resolver statistics.
    pub resolver_stats: ResolverStats,
    /// Per-muscle metrics.
    pub muscles: Vec<MuscleSummary>,
    /// Distribution metrics.
    pub distribution: Distribution,
    /// Limit violations.
    pub violations: Violations,
    /// Wall time of the integration (s), recording included.
    pub wall_time_s: f64,
    /// Of `wall_time_s`, the time spent recording (s): writing `trajectory.csv`, building
    /// this summary, the `so_distance` column. The rest is the simulation itself (model,
    /// controller, resolver, integrator), which is what `cargo run --release --example bench`
    /// times.
    #[serde(default)]
    pub recording_wall_time_s: f64,
    /// Where the command's wall time went (the command line fills it in; `None` elsewhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_split_s: Option<WallSplit>,
    /// External loads: work, peak forces, deviation of unknown point loads ([`crate::model::loads`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub loads: Vec<crate::report::loads::LoadSummary>,
    /// Actuators other than muscles: peak and RMS actuation, share of the generalized forces
    /// and the residual/reserve verdicts ([`crate::report::actuators`]); absent without
    /// actuators.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuators: Option<crate::report::actuators::ActuatorReport>,
    /// The metabolic cost along the run (`sinew simulate --metabolics`; excitation recovered
    /// from the activation dynamics, [`crate::report::metabolics::RunMetabolics`]); absent
    /// when not computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metabolics: Option<crate::report::metabolics::MetabolicsSummary>,
    /// What the run chose for a closed loop along a motion because the user did not
    /// ([`crate::io::problem::ClosedLoopPreparation`]: the filters, and for a model without a
    /// problem file the tracking gains and tolerances); absent when nothing was chosen.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closed_loop: Option<crate::io::problem::ClosedLoopPreparation>,
    /// Along a motion: where a conditional path point joins or leaves its muscle's path
    /// ([`crate::report::path_switches`]): the path length jumps there, and `V` with it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub path_switches: Vec<crate::report::path_switches::PathSwitch>,
}

/// Whether every coordinate is rotational (an empty list, from a summary that leaves the
/// types out, counts as all rotational).
pub(crate) fn all_rotational(types: &[MotionType]) -> bool {
    types.iter().all(|t| *t == MotionType::Rotational)
}

/// Normalised Shannon entropy of non-negative shares (1 for equal shares).
pub(crate) fn normalised_entropy(shares: &[f64]) -> f64 {
    let n = shares.len();
    if n < 2 {
        return 1.0;
    }
    let h: f64 = shares.iter().filter(|&&s| s > 0.0).map(|&s| -s * s.ln()).sum();
    h / (n as f64).ln()
}

/// Gini coefficient of non-negative values (0 = equal).
pub(crate) fn gini(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let sum: f64 = values.iter().sum();
    if n < 2.0 || sum <= 0.0 {
        return 0.0;
    }
    let mut abs_diff = 0.0;
    for a in values {
        for b in values {
            abs_diff += (a - b).abs();
        }
    }
    abs_diff / (2.0 * n * sum)
}

fn shares(v: &[f64]) -> Vec<f64> {
    let s: f64 = v.iter().sum();
    if s > 0.0 {
        v.iter().map(|x| x / s).collect()
    } else {
        vec![0.0; v.len()]
    }
}

/// Per-muscle running sums of a [`SummaryBuilder`].
#[derive(Clone, Debug, Default)]
struct MuscleAcc {
    sum_u: f64,
    sum_u2: f64,
    peak_rate: f64,
    peak_force: f64,
    peak_activation: f64,
    outside_unit: usize,
    above_a_max: usize,
    below_a_min: usize,
    below_force_min: usize,
    above_force_max: usize,
    slack_onset: Option<f64>,
    effort: f64,
    prev_abs_u: Option<f64>,
}

/// Builds the [`RunSummary`] as the run goes (an [`Observer`]): running sums only, so memory
/// does not grow with the run's length. [`summarise`] feeds it a stored trace.
#[derive(Clone, Debug)]
pub struct SummaryBuilder {
    n: usize,
    /// What each coordinate measures (which errors are degrees, which metres).
    types: Vec<MotionType>,
    dt: f64,
    target: Vec<f64>,
    f_max: Vec<f64>,
    limits: Vec<crate::model::MuscleLimits>,
    records: usize,
    sq: f64,
    max_err: f64,
    sq_per: Vec<f64>,
    max_per: Vec<f64>,
    sq_m: f64,
    max_err_m: f64,
    settled_from: Option<f64>,
    v0: Option<f64>,
    vdot_positive: usize,
    max_zeta_rate_error: f64,
    max_gap: f64,
    flags: [usize; 4],
    muscles: Vec<MuscleAcc>,
    last: Option<StepRecord>,
    loads: crate::report::loads::LoadAccumulator,
    actuators: Option<crate::report::actuators::ActuatorAccumulator>,
}

impl SummaryBuilder {
    /// A builder for a run of `p` with options `o`.
    pub fn new(p: &Problem, o: &SimOptions) -> Self {
        let m = p.model.n_muscles();
        SummaryBuilder {
            n: p.model.dof(),
            types: p.model.tree.motion_types().to_vec(),
            dt: o.dt_s,
            target: p.reference.target(),
            f_max: p.model.muscles.iter().map(|mu| mu.hill.f_max).collect(),
            limits: p.limits.clone(),
            records: 0,
            sq: 0.0,
            max_err: 0.0,
            sq_per: vec![0.0; p.model.dof()],
            max_per: vec![0.0; p.model.dof()],
            sq_m: 0.0,
            max_err_m: 0.0,
            settled_from: None,
            v0: None,
            vdot_positive: 0,
            max_zeta_rate_error: 0.0,
            max_gap: 0.0,
            flags: [0; 4],
            muscles: vec![MuscleAcc { peak_activation: f64::NEG_INFINITY, ..MuscleAcc::default() }; m],
            last: None,
            loads: crate::report::loads::LoadAccumulator::new(&p.loads, p.model.dof(), o.dt_s),
            actuators: (!p.actuators.is_empty())
                .then(|| crate::report::actuators::ActuatorAccumulator::new(&p.model.tree, &p.actuators)),
        }
    }

    /// Report each unknown point load's largest deviation from these paths (one position
    /// per record, from [`crate::run::simulate::nominal_point_paths`]).
    pub fn with_nominal_paths(mut self, paths: Vec<Option<Vec<nalgebra::Vector3<f64>>>>) -> Self {
        self.loads = self.loads.with_nominal_paths(paths);
        self
    }

    /// Records seen so far.
    pub fn records(&self) -> usize {
        self.records
    }

    fn add(&mut self, r: &StepRecord) {
        let n = self.n;
        self.records += 1;
        let (mut worst_target, mut worst_target_m): (f64, f64) = (0.0, 0.0);
        for j in 0..n {
            let t = self.types[j];
            let e = t.to_display(r.q[j] - r.q_ref[j]);
            let to_target = t.to_display(r.q[j] - self.target[j]).abs();
            self.sq_per[j] += e * e;
            self.max_per[j] = self.max_per[j].max(e.abs());
            if t == MotionType::Translational {
                self.sq_m += e * e;
                self.max_err_m = self.max_err_m.max(e.abs());
                worst_target_m = worst_target_m.max(to_target);
            } else {
                self.sq += e * e;
                self.max_err = self.max_err.max(e.abs());
                worst_target = worst_target.max(to_target);
            }
        }
        if worst_target <= SETTLING_TOLERANCE_DEG && worst_target_m <= SETTLING_TOLERANCE_M {
            self.settled_from.get_or_insert(r.t);
        } else {
            self.settled_from = None;
        }
        self.v0.get_or_insert(r.v);
        self.vdot_positive += (r.v_rate_actual > 0.0) as usize;
        self.max_zeta_rate_error = self.max_zeta_rate_error.max(r.zeta_rate_error);
        if r.status == crate::resolver::ResolveStatus::Solved {
            let gap = (r.v_rate_actual - r.v_rate_design).abs() / r.v_rate_design.abs().max(1e-300);
            self.max_gap = self.max_gap.max(gap);
        }
        let mut flags = [false; 4];
        for (i, acc) in self.muscles.iter_mut().enumerate() {
            let (lim, f_max) = (&self.limits[i], self.f_max[i]);
            let (u, phi, a) = (r.u[i], r.phi[i], r.activation[i]);
            let above_a = a > lim.a_max + LIMIT_TOLERANCE;
            let below_a = a < lim.a_min - LIMIT_TOLERANCE;
            let below_f = phi < (lim.force_min_frac - LIMIT_TOLERANCE) * f_max;
            let above_f = phi > (lim.force_max_frac + LIMIT_TOLERANCE) * f_max;
            flags[0] |= above_a;
            flags[1] |= below_a;
            flags[2] |= below_f;
            flags[3] |= above_f;
            acc.above_a_max += above_a as usize;
            acc.below_a_min += below_a as usize;
            acc.above_force_max += above_f as usize;
            acc.below_force_min += below_f as usize;
            acc.sum_u += u;
            acc.sum_u2 += u * u;
            acc.peak_rate = acc.peak_rate.max(u.abs());
            acc.peak_force = acc.peak_force.max(phi);
            acc.peak_activation = acc.peak_activation.max(a);
            acc.outside_unit += !(0.0..=1.0).contains(&a) as usize;
            if acc.slack_onset.is_none() && phi < SLACK_FORCE_FRAC * f_max {
                acc.slack_onset = Some(r.t);
            }
            // Effort ∫|u|dt by the left rectangle rule: a record's rate counts once the
            // next record shows the step was taken.
            if let Some(prev) = acc.prev_abs_u {
                acc.effort += prev * self.dt;
            }
            acc.prev_abs_u = Some(u.abs());
        }
        for k in 0..4 {
            self.flags[k] += flags[k] as usize;
        }
        self.loads.add(r);
        if let Some(acc) = &mut self.actuators {
            acc.add(r.q.as_slice(), r.actuator_force.as_slice(), r.muscle_torque.as_slice());
        }
        match &mut self.last {
            Some(l) => l.clone_from(r),
            None => self.last = Some(r.clone()),
        }
    }

    /// The summary of the finished run `run` of `p` (static optimisation at its final posture
    /// included).
    pub fn finish(&self, p: &Problem, run: &Simulation) -> RunSummary {
        let n = self.n;
        let m = self.muscles.len();
        let dt = self.dt;
        let last = self.last.as_ref().unwrap_or(&run.last);
        let records = self.records.max(1);
        let final_err: Vec<f64> = (0..n).map(|j| self.types[j].to_display(last.q[j] - last.q_ref[j]).abs()).collect();
        let is_t = |j: &usize| self.types[*j] == MotionType::Translational;
        let n_t = (0..n).filter(is_t).count();
        let worst =
            |translational: bool| (0..n).filter(|j| is_t(j) == translational).map(|j| final_err[j]).fold(0.0, f64::max);
        let tracking = Tracking {
            rms_error_deg: if n > n_t { (self.sq / (records * (n - n_t)) as f64).sqrt() } else { 0.0 },
            final_error_deg: worst(false),
            settling_time_s: self.settled_from,
            max_error_deg: self.max_err,
            rms_error_m: (n_t > 0).then(|| (self.sq_m / (records * n_t) as f64).sqrt()),
            final_error_m: (n_t > 0).then(|| worst(true)),
            max_error_m: (n_t > 0).then_some(self.max_err_m),
            final_error_per_joint_deg: final_err,
            rms_error_per_coordinate: self.sq_per.iter().map(|s| (s / records as f64).sqrt()).collect(),
            max_error_per_coordinate: self.max_per.clone(),
            coordinates: p.model.tree.coordinate_names(),
        };
        let lyapunov = Lyapunov {
            v0: self.v0.unwrap_or(last.v),
            v_end: last.v,
            frac_vdot_positive: self.vdot_positive as f64 / records as f64,
            max_zeta_rate_error: self.max_zeta_rate_error,
            max_vdot_rel_gap_solved: self.max_gap,
        };
        let st = &run.stats;
        let resolver_stats = ResolverStats {
            evaluations: st.evaluations,
            mean_solve_us: st.total_solve_us / st.evaluations.max(1) as f64,
            max_solve_us: st.max_solve_us,
            saturated: st.saturated,
            failed: st.failed,
            mean_iterations: st.iterations as f64 / st.evaluations.max(1) as f64,
            infeasible_targets: st.infeasible_targets,
            steps: st.steps,
            rejected_steps: st.rejected_steps,
            floor_steps: st.floor_steps,
        };
        let effort: Vec<f64> = self.muscles.iter().map(|a| a.effort).collect();
        let effort_sh = shares(&effort);
        let final_act: Vec<f64> = (0..m).map(|i| last.activation[i].max(0.0)).collect();
        let act_sh = shares(&final_act);
        // Static optimisation at the final posture for the final torque τ = RᵀΦ (+ D f, over
        // the muscles and the actuators).
        let arms = p.model.moment_arms(last.q.as_slice());
        let mut torque = arms.tr_mul(&last.phi);
        let so = if p.actuators.is_empty() {
            static_optimisation(
                &p.model,
                last.q.as_slice(),
                Some(torque.as_slice()),
                &p.limits,
                p.static_opt.cost,
                &p.name,
            )
            .ok()
        } else {
            let mut map = crate::model::actuators::ActuatorMap::new(n, p.actuators.len());
            map.update(&p.actuators, &p.model.tree, &p.model.tree.frames(last.q.as_slice()));
            torque.gemv(1.0, &map.d, &last.actuator_force, 1.0);
            crate::sim::static_optimisation_actuated(
                &p.model,
                &p.actuators,
                last.q.as_slice(),
                Some(torque.as_slice()),
                &p.limits,
                p.static_opt.cost,
                &p.name,
            )
            .ok()
            .map(|(phi, _)| phi)
        };
        let k = records as f64;
        let muscles: Vec<MuscleSummary> = p
            .model
            .muscles
            .iter()
            .enumerate()
            .map(|(i, mu)| {
                let a = &self.muscles[i];
                MuscleSummary {
                    name: mu.name.clone(),
                    mean_rate: a.sum_u / k,
                    rms_rate: (a.sum_u2 / k).sqrt(),
                    peak_rate: a.peak_rate,
                    final_rate: last.u[i],
                    peak_force_n: a.peak_force,
                    final_force_n: last.phi[i],
                    final_force_frac: last.phi[i] / mu.hill.f_max,
                    peak_activation: a.peak_activation,
                    final_activation: last.activation[i],
                    time_activation_outside_unit_s: a.outside_unit as f64 * dt,
                    time_below_force_min_s: a.below_force_min as f64 * dt,
                    time_above_a_max_s: a.above_a_max as f64 * dt,
                    time_below_a_min_s: a.below_a_min as f64 * dt,
                    time_above_force_max_s: a.above_force_max as f64 * dt,
                    slack_onset_s: a.slack_onset,
                    effort_share: effort_sh[i],
                    final_activation_share: act_sh[i],
                    static_opt_force_n: so.as_ref().map(|f| f[i]),
                    static_opt_force_frac: so.as_ref().map(|f| f[i] / mu.hill.f_max),
                }
            })
            .collect();
        let distribution = Distribution {
            activation_share_entropy: normalised_entropy(&act_sh),
            activation_share_gini: gini(&final_act),
            effort_share_entropy: normalised_entropy(&effort_sh),
            force_distance_from_static_opt: so.as_ref().map(|f| {
                let fmax = DVec::from_iterator(m, p.model.muscles.iter().map(|mu| mu.hill.f_max));
                ((&last.phi - f).component_div(&fmax)).norm()
            }),
        };
        RunSummary {
            problem: p.name.clone(),
            resolver: run.options.resolver.name().to_string(),
            t_end: last.t,
            dt,
            seed: run.options.seed,
            initial_q_deg: run.initial.q.iter().zip(&self.types).map(|(x, t)| t.to_display(*x)).collect(),
            target_q_deg: self.target.iter().zip(&self.types).map(|(x, t)| t.to_display(*x)).collect(),
            motion_types: self.types.clone(),
            tracking,
            lyapunov,
            resolver_stats,
            muscles,
            distribution,
            violations: Violations {
                steps_activation_above_max: self.flags[0],
                steps_activation_below_min: self.flags[1],
                steps_force_below_min: self.flags[2],
                steps_force_above_max: self.flags[3],
                steps: self.records,
            },
            wall_time_s: run.wall_time_s,
            recording_wall_time_s: run.recording_wall_time_s,
            wall_split_s: None,
            loads: self.loads.finish(),
            actuators: self.actuators.as_ref().map(|a| a.finish()),
            metabolics: None,
            closed_loop: None,
            path_switches: p
                .reference
                .motion()
                .map(|m| crate::report::path_switches::path_switches(&p.model, m))
                .unwrap_or_default(),
        }
    }
}

impl Observer for SummaryBuilder {
    fn record(&mut self, rec: &StepRecord) -> crate::Result<()> {
        self.add(rec);
        Ok(())
    }
}

/// Summarise a run whose records are in memory (`run.trace`; [`crate::run::simulate::simulate()`]).
pub fn summarise(p: &Problem, run: &Simulation) -> RunSummary {
    summarise_with_paths(p, run, Vec::new())
}

/// [`summarise`] with the unknown point loads' paths in the run without them
/// ([`crate::run::simulate::nominal_point_paths`]), for their `max_deviation_m`.
pub fn summarise_with_paths(
    p: &Problem,
    run: &Simulation,
    paths: Vec<Option<Vec<nalgebra::Vector3<f64>>>>,
) -> RunSummary {
    let mut b = SummaryBuilder::new(p, &run.options).with_nominal_paths(paths);
    for r in &run.trace.steps {
        b.add(r);
    }
    b.finish(p, run)
}
