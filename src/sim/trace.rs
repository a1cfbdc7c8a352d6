//! The per-step record of a simulation (method.md §5) and its CSV form.

use crate::math::DVec;
use crate::resolver::ResolveStatus;
use std::io::Write;

/// What is recorded at the start of each step (the first right-hand-side evaluation), and
/// once more at `t_end`.
#[derive(Clone, Debug)]
pub struct StepRecord {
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
}

/// Statistics over *every* resolver evaluation (4 per RK4 step), not only recorded ones.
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
    /// Muscle names (CSV headers).
    pub muscle_names: Vec<String>,
    /// One record per step plus the final state.
    pub steps: Vec<StepRecord>,
    /// Statistics over all evaluations.
    pub stats: EvalStats,
}

impl Trace {
    /// Write `trajectory.csv`: one row per record, a header naming every column (angles in
    /// rad, with `_deg` copies for reading by eye).
    pub fn write_csv<W: Write>(&self, mut out: W) -> std::io::Result<()> {
        let mut h: Vec<String> = vec!["t_s".into()];
        for j in &self.joint_names {
            h.push(format!("q_{j}_rad"));
        }
        for j in &self.joint_names {
            h.push(format!("qdot_{j}_rad_s"));
        }
        for j in &self.joint_names {
            h.push(format!("qref_{j}_rad"));
        }
        for j in &self.joint_names {
            h.push(format!("q_{j}_deg"));
        }
        for (prefix, unit) in [("S", "m"), ("force", "n"), ("u", "m_s"), ("activation", "1")] {
            for m in &self.muscle_names {
                h.push(format!("{prefix}_{m}_{unit}"));
            }
        }
        h.extend(
            ["V", "Vdot_design", "Vdot_actual", "zeta_rate_error", "status", "residual", "solve_us"]
                .iter()
                .map(|s| s.to_string()),
        );
        writeln!(out, "{}", h.join(","))?;
        for r in &self.steps {
            let mut row: Vec<String> = vec![format!("{:.6}", r.t)];
            let push = |row: &mut Vec<String>, v: &DVec| row.extend(v.iter().map(|x| format!("{x:.9e}")));
            push(&mut row, &r.q);
            push(&mut row, &r.qd);
            push(&mut row, &r.q_ref);
            row.extend(r.q.iter().map(|x| format!("{:.6}", x.to_degrees())));
            push(&mut row, &r.s);
            push(&mut row, &r.phi);
            push(&mut row, &r.u);
            push(&mut row, &r.activation);
            let status = match &r.status {
                ResolveStatus::Solved => "solved",
                ResolveStatus::Saturated => "saturated",
                ResolveStatus::Failed(_) => "failed",
            };
            row.extend([
                format!("{:.9e}", r.v),
                format!("{:.9e}", r.v_rate_design),
                format!("{:.9e}", r.v_rate_actual),
                format!("{:.9e}", r.zeta_rate_error),
                status.to_string(),
                format!("{:.3e}", r.residual),
                format!("{:.2}", r.solve_us),
            ]);
            writeln!(out, "{}", row.join(","))?;
        }
        Ok(())
    }
}
