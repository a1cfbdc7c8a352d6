//! Run summaries (method.md §6; the `summary.json` of interfaces.md).
//!
//! Everything here is computed from a finished [`Simulation`]; nothing is hard-coded.

use crate::math::DVec;
use crate::problem::Problem;
use crate::sim::{static_optimisation, Simulation};
use serde::{Deserialize, Serialize};

/// Tolerance of the settling criterion (deg): every joint within this of the target, and
/// staying there (method.md §6).
pub const SETTLING_TOLERANCE_DEG: f64 = 1.0;
/// A muscle counts as slack when its force drops below this fraction of `F_max`.
pub const SLACK_FORCE_FRAC: f64 = 1e-6;

/// Tracking metrics.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Tracking {
    /// RMS of `q − q_d` over all recorded steps and joints (deg).
    pub rms_error_deg: f64,
    /// Largest joint error `|q − q_d|` at `t_end` (deg).
    pub final_error_deg: f64,
    /// First time after which every joint stays within 1° of the target (s); `null` if never.
    pub settling_time_s: Option<f64>,
    /// Per-joint error at `t_end` (deg).
    pub final_error_per_joint_deg: Vec<f64>,
    /// Largest joint error over the run (deg).
    pub max_error_deg: f64,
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
    /// Right-hand-side evaluations (4 per RK4 step, plus the final one).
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
    /// Time with force below the QP's `Φ_min` (s).
    pub time_below_force_min_s: f64,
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
    /// Steps where some muscle has `Φ > Φ_max`.
    pub steps_force_above_max: usize,
    /// Recorded steps.
    pub steps: usize,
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
    /// Initial posture (deg).
    pub initial_q_deg: Vec<f64>,
    /// Target posture (deg).
    pub target_q_deg: Vec<f64>,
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
    /// Wall time of the integration (s).
    pub wall_time_s: f64,
}

/// Normalised Shannon entropy of non-negative shares (1 for equal shares).
pub fn normalised_entropy(shares: &[f64]) -> f64 {
    let n = shares.len();
    if n < 2 {
        return 1.0;
    }
    let h: f64 = shares.iter().filter(|&&s| s > 0.0).map(|&s| -s * s.ln()).sum();
    h / (n as f64).ln()
}

/// Gini coefficient of non-negative values (0 = equal).
pub fn gini(values: &[f64]) -> f64 {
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

/// Summarise a run.
pub fn summarise(p: &Problem, run: &Simulation) -> RunSummary {
    let steps = &run.trace.steps;
    let n = p.model.dof();
    let m = p.model.n_muscles();
    let dt = run.options.dt_s;
    let target = p.reference.target();
    let last = steps.last().expect("a run records at least one step");
    // Tracking.
    let mut sq = 0.0;
    let mut max_err: f64 = 0.0;
    let mut settled_from: Option<f64> = None;
    for r in steps {
        let mut worst_target: f64 = 0.0;
        for j in 0..n {
            let e = (r.q[j] - r.q_ref[j]).to_degrees();
            sq += e * e;
            max_err = max_err.max(e.abs());
            worst_target = worst_target.max((r.q[j] - target[j]).to_degrees().abs());
        }
        if worst_target <= SETTLING_TOLERANCE_DEG {
            settled_from.get_or_insert(r.t);
        } else {
            settled_from = None;
        }
    }
    let final_err: Vec<f64> = (0..n).map(|j| (last.q[j] - last.q_ref[j]).to_degrees().abs()).collect();
    let tracking = Tracking {
        rms_error_deg: (sq / (steps.len() * n) as f64).sqrt(),
        final_error_deg: final_err.iter().cloned().fold(0.0, f64::max),
        settling_time_s: settled_from,
        final_error_per_joint_deg: final_err,
        max_error_deg: max_err,
    };
    // Lyapunov.
    let pos = steps.iter().filter(|r| r.v_rate_actual > 0.0).count();
    let gap = steps
        .iter()
        .filter(|r| r.status == crate::resolver::ResolveStatus::Solved)
        .map(|r| (r.v_rate_actual - r.v_rate_design).abs() / r.v_rate_design.abs().max(1e-300))
        .fold(0.0, f64::max);
    let lyapunov = Lyapunov {
        v0: steps[0].v,
        v_end: last.v,
        frac_vdot_positive: pos as f64 / steps.len() as f64,
        max_zeta_rate_error: steps.iter().map(|r| r.zeta_rate_error).fold(0.0, f64::max),
        max_vdot_rel_gap_solved: gap,
    };
    let st = &run.trace.stats;
    let resolver_stats = ResolverStats {
        evaluations: st.evaluations,
        mean_solve_us: st.total_solve_us / st.evaluations.max(1) as f64,
        max_solve_us: st.max_solve_us,
        saturated: st.saturated,
        failed: st.failed,
        mean_iterations: st.iterations as f64 / st.evaluations.max(1) as f64,
    };
    // Per muscle. Integrals over the recorded steps (left rectangle rule, step dt).
    let effort: Vec<f64> = (0..m).map(|i| steps[..steps.len() - 1].iter().map(|r| r.u[i].abs() * dt).sum()).collect();
    let effort_sh = shares(&effort);
    let final_act: Vec<f64> = (0..m).map(|i| last.activation[i].max(0.0)).collect();
    let act_sh = shares(&final_act);
    let so = static_optimisation(&p.model, last.q.as_slice(), &p.limits, &p.name).ok();
    let mut viol = Violations {
        steps_activation_above_max: 0,
        steps_activation_below_min: 0,
        steps_force_below_min: 0,
        steps_force_above_max: 0,
        steps: steps.len(),
    };
    for r in steps {
        let mut flags = [false; 4];
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let lim = &p.limits[i];
            flags[0] |= r.activation[i] > lim.a_max + 1e-6;
            flags[1] |= r.activation[i] < lim.a_min - 1e-6;
            flags[2] |= r.phi[i] < lim.force_min(&mu.hill) - 1e-6 * mu.hill.f_max;
            flags[3] |= r.phi[i] > lim.force_max(&mu.hill) + 1e-6 * mu.hill.f_max;
        }
        viol.steps_activation_above_max += flags[0] as usize;
        viol.steps_activation_below_min += flags[1] as usize;
        viol.steps_force_below_min += flags[2] as usize;
        viol.steps_force_above_max += flags[3] as usize;
    }
    let muscles: Vec<MuscleSummary> = p
        .model
        .muscles
        .iter()
        .enumerate()
        .map(|(i, mu)| {
            let u: Vec<f64> = steps.iter().map(|r| r.u[i]).collect();
            let k = u.len() as f64;
            let lim = &p.limits[i];
            MuscleSummary {
                name: mu.name.clone(),
                mean_rate: u.iter().sum::<f64>() / k,
                rms_rate: (u.iter().map(|x| x * x).sum::<f64>() / k).sqrt(),
                peak_rate: u.iter().map(|x| x.abs()).fold(0.0, f64::max),
                final_rate: last.u[i],
                peak_force_n: steps.iter().map(|r| r.phi[i]).fold(0.0, f64::max),
                final_force_n: last.phi[i],
                final_force_frac: last.phi[i] / mu.hill.f_max,
                peak_activation: steps.iter().map(|r| r.activation[i]).fold(f64::NEG_INFINITY, f64::max),
                final_activation: last.activation[i],
                time_activation_outside_unit_s: steps.iter().filter(|r| !(0.0..=1.0).contains(&r.activation[i])).count()
                    as f64
                    * dt,
                time_below_force_min_s: steps.iter().filter(|r| r.phi[i] < lim.force_min(&mu.hill)).count() as f64 * dt,
                slack_onset_s: steps.iter().find(|r| r.phi[i] < SLACK_FORCE_FRAC * mu.hill.f_max).map(|r| r.t),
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
        initial_q_deg: run.initial.q.iter().map(|x| x.to_degrees()).collect(),
        target_q_deg: target.iter().map(|x| x.to_degrees()).collect(),
        tracking,
        lyapunov,
        resolver_stats,
        muscles,
        distribution,
        violations: viol,
        wall_time_s: run.wall_time_s,
    }
}
