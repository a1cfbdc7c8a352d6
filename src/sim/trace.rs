//! The per-step record of a simulation (method.md §5) and its CSV form.

use super::observer::{Observer, RunInfo};
use crate::error::{Result, SinewError};
use crate::math::DVec;
use crate::resolver::ResolveStatus;
use std::io::Write;
use std::path::{Path, PathBuf};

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
    /// `‖(Φ − Φ_SO)/F_max‖₂`: distance of the forces from static optimisation at this
    /// posture, torque `RᵀΦ` and contractile lengths (NaN when that is infeasible).
    pub so_distance: f64,
    /// External loads, one value per `load_<name>_…` column ([`crate::loads::Loads::column_names`]).
    pub loads: Vec<f64>,
}

impl StepRecord {
    /// A zeroed record for `n` coordinates and `m` muscles (a reused buffer).
    pub fn zeros(n: usize, m: usize) -> Self {
        StepRecord {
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
            loads: Vec::new(),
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
    /// Muscle names (CSV headers).
    pub muscle_names: Vec<String>,
    /// External-load columns (CSV headers, after the others).
    pub load_columns: Vec<String>,
    /// One record per step plus the final state.
    pub steps: Vec<StepRecord>,
    /// Statistics over all evaluations.
    pub stats: EvalStats,
}

/// The header of `trajectory.csv` for these coordinate and muscle names, then the
/// external-load columns.
pub fn csv_header_with_loads(joint_names: &[String], muscle_names: &[String], load_columns: &[String]) -> String {
    let mut h = csv_header(joint_names, muscle_names);
    for c in load_columns {
        h.push(',');
        h.push_str(c);
    }
    h
}

/// The header of `trajectory.csv` for these coordinate and muscle names.
pub fn csv_header(joint_names: &[String], muscle_names: &[String]) -> String {
    let mut h: Vec<String> = vec!["t_s".into()];
    for j in joint_names {
        h.push(format!("q_{j}_rad"));
    }
    for j in joint_names {
        h.push(format!("qdot_{j}_rad_s"));
    }
    for j in joint_names {
        h.push(format!("qref_{j}_rad"));
    }
    for j in joint_names {
        h.push(format!("q_{j}_deg"));
    }
    for (prefix, unit) in [("S", "m"), ("force", "n"), ("u", "m_s"), ("activation", "1")] {
        for m in muscle_names {
            h.push(format!("{prefix}_{m}_{unit}"));
        }
    }
    h.extend(
        ["V", "Vdot_design", "Vdot_actual", "zeta_rate_error", "status", "residual", "solve_us", "so_distance"]
            .iter()
            .map(|s| s.to_string()),
    );
    h.join(",")
}

/// Write one record as a `trajectory.csv` row (with its newline) into `out`: time and angles
/// in degrees as `{:.6}`, every other value as `{:.9e}` but the residual (`{:.3e}`), the
/// solve time (`{:.2}`) and `so_distance` (`{:.6e}`), through [`crate::numfmt`].
pub fn write_csv_row<W: Write>(out: &mut W, r: &StepRecord) -> std::io::Result<()> {
    use crate::numfmt::{push_fixed, push_sci};
    let mut s: Vec<u8> = Vec::with_capacity(24 * (4 * r.q.len() + 4 * r.s.len() + r.loads.len() + 10));
    push_fixed(&mut s, r.t, 6);
    for v in [&r.q, &r.qd, &r.q_ref] {
        for x in v.iter() {
            s.push(b',');
            push_sci(&mut s, *x, 10);
        }
    }
    for x in r.q.iter() {
        s.push(b',');
        push_fixed(&mut s, x.to_degrees(), 6);
    }
    for v in [&r.s, &r.phi, &r.u, &r.activation] {
        for x in v.iter() {
            s.push(b',');
            push_sci(&mut s, *x, 10);
        }
    }
    let status = match &r.status {
        ResolveStatus::Solved => "solved",
        ResolveStatus::Saturated => "saturated",
        ResolveStatus::Failed(_) => "failed",
    };
    for x in [r.v, r.v_rate_design, r.v_rate_actual, r.zeta_rate_error] {
        s.push(b',');
        push_sci(&mut s, x, 10);
    }
    s.push(b',');
    s.extend_from_slice(status.as_bytes());
    s.push(b',');
    push_sci(&mut s, r.residual, 4);
    s.push(b',');
    push_fixed(&mut s, r.solve_us, 2);
    s.push(b',');
    push_sci(&mut s, r.so_distance, 7);
    for x in &r.loads {
        s.push(b',');
        push_sci(&mut s, *x, 10);
    }
    s.push(b'\n');
    out.write_all(&s)
}

impl Trace {
    /// Write `trajectory.csv`: one row per record, a header naming every column (angles in
    /// rad, with `_deg` copies for reading by eye).
    pub fn write_csv<W: Write>(&self, mut out: W) -> std::io::Result<()> {
        writeln!(out, "{}", csv_header_with_loads(&self.joint_names, &self.muscle_names, &self.load_columns))?;
        for r in &self.steps {
            write_csv_row(&mut out, r)?;
        }
        Ok(())
    }
}

/// Streams `trajectory.csv` as the run goes (memory does not grow with `t_end`): rows go to a
/// temporary sibling of the target, [`CsvTrace::commit`] moves it into place, and a
/// `CsvTrace` dropped without commit removes the temporary file.
pub struct CsvTrace {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
}

impl CsvTrace {
    /// Start writing `path` (through a temporary sibling).
    pub fn create(path: &Path) -> Result<CsvTrace> {
        let tmp = crate::output::temporary_sibling(path);
        let file = std::fs::File::create(&tmp).map_err(|source| SinewError::Io {
            path: tmp.clone(),
            action: "write",
            source,
        })?;
        Ok(CsvTrace { path: path.to_path_buf(), tmp, out: Some(std::io::BufWriter::new(file)) })
    }

    fn io(&self, source: std::io::Error) -> SinewError {
        SinewError::Io { path: self.path.clone(), action: "write", source }
    }

    /// Flush and move the file into place (also after a failed run: the rows up to the
    /// failure are kept).
    pub fn commit(mut self) -> Result<()> {
        let out = self.out.take().expect("a CsvTrace is committed once");
        let file = out.into_inner().map_err(|e| self.io(e.into_error()))?;
        file.sync_all().map_err(|e| self.io(e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| self.io(e))
    }
}

impl Drop for CsvTrace {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

impl Observer for CsvTrace {
    fn start(&mut self, info: &RunInfo) {
        let header = csv_header_with_loads(&info.joint_names, &info.muscle_names, &info.load_columns);
        if let Some(out) = self.out.as_mut() {
            // A failure here shows again at the first record.
            let _ = writeln!(out, "{header}");
        }
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        let r = match self.out.as_mut() {
            Some(out) => write_csv_row(out, rec),
            None => Ok(()),
        };
        r.map_err(|e| self.io(e))
    }
}
