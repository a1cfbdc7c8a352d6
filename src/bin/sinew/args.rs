//! Flags shared by several commands, and the argument parsers.

use anyhow::{bail, Result};
use sinew::io::problem::{ActuatorPatch, PatchError, ProblemSource};
use sinew::sim::SimOptions;
use sinew::Problem;
use std::path::{Path, PathBuf};

pub fn parse_shard_arg(s: &str) -> std::result::Result<(usize, usize), String> {
    sinew::run::study::parse_shard(s)
}

/// Flags shared by the commands that simulate; each overrides the problem file's setting.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Seed of the random initial posture.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Duration (s).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Step (s): the fixed step of rk4/euler, the record step of every integrator.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Integrator: rk4, euler or dopri5 (default: the problem's `simulation.integrator`).
    #[arg(long)]
    pub integrator: Option<sinew::sim::Integrator>,
    /// Relative tolerance of dopri5 (default: the problem's `simulation.adaptive.rtol`).
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of dopri5 on coordinates and tendon lengths, rad or m (default: the
    /// problem's `simulation.adaptive.atol`; velocities use `simulation.adaptive.atol_velocity`).
    #[arg(long)]
    pub atol: Option<f64>,
    /// Output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip the PNG figures.
    #[arg(long)]
    pub no_plots: bool,
    #[command(flatten)]
    pub motion: MotionArgs,
    #[command(flatten)]
    pub actuators: ActuatorArgs,
}

/// `--actuators FILE.xml` (repeatable) `[--replace-actuators] [--reserves F_OPT
/// [--reserve-weight W]]`: actuators other than muscles (residuals, reserves) beside the
/// problem's own, as OpenSim's tools take `force_set_files`.
#[derive(clap::Args, Clone, Default)]
pub struct ActuatorArgs {
    /// OpenSim actuator file (a ForceSet of CoordinateActuator, PointActuator, TorqueActuator,
    /// e.g. residual and reserve actuators): appended to the model's actuators (repeatable).
    #[arg(long = "actuators", value_name = "FILE.xml")]
    pub files: Vec<PathBuf>,
    /// Replace the model's own actuators by the files' (OpenSim's `replace_force_set`, but
    /// muscles and passive forces stay).
    #[arg(long)]
    pub replace_actuators: bool,
    /// Add a reserve actuator `<coordinate>_reserve` on every coordinate with this optimal
    /// force (N·m per unit control; N for a translation), as OpenSim's reserve
    /// CoordinateActuators (unbounded controls); 0 adds none.
    #[arg(long, value_name = "F_OPT", allow_hyphen_values = true)]
    pub reserves: Option<f64>,
    /// Weight of each reserve's control squared in the cost (default 1, OpenSim's): the same
    /// as a reserve of optimal force F_OPT/√W.
    #[arg(long, value_name = "W", requires = "reserves", allow_hyphen_values = true)]
    pub reserve_weight: Option<f64>,
}

impl ActuatorArgs {
    /// The actuators to patch in (files read; bad reserve values name their flag).
    pub fn patch(&self) -> Result<ActuatorPatch> {
        match ActuatorPatch::read(&self.files, self.replace_actuators, self.reserves, self.reserve_weight) {
            Ok(patch) => {
                for n in &patch.notes {
                    crate::report::note(format!("note: {n}"));
                }
                Ok(patch)
            }
            Err(PatchError::File(e)) => Err(e.into()),
            Err(PatchError::Reserves(e)) => {
                let flag = if e.field.contains("weight") { "--reserve-weight" } else { "--reserves" };
                bail!("{flag}: {}", e.reason)
            }
        }
    }

    /// The source with the actuators patched in ([`ProblemSource::with_actuators`]).
    pub fn apply(&self, source: ProblemSource) -> Result<ProblemSource> {
        Ok(source.with_actuators(&self.patch()?)?)
    }
}

/// `--motion FILE [--lowpass-hz F]`: an OpenSim motion as the reference (replacing the problem
/// file's), columns matched by coordinate name.
#[derive(clap::Args, Clone, Default)]
pub struct MotionArgs {
    /// Motion to follow (.mot/.sto, or CSV with a header): replaces the problem's reference.
    #[arg(long)]
    pub motion: Option<PathBuf>,
    /// Zero-phase Butterworth low-pass of the motion (cut-off in Hz, e.g. 6).
    #[arg(long, requires = "motion")]
    pub lowpass_hz: Option<f64>,
}

impl MotionArgs {
    /// The source with the motion as its reference, or as it is.
    pub fn apply(&self, source: ProblemSource) -> ProblemSource {
        match &self.motion {
            Some(motion) => source.with_motion(motion, self.lowpass_hz),
            None => source,
        }
    }
}

impl RunArgs {
    /// The problem at `path` with the motion and the actuators applied, validated once.
    pub fn load(&self, path: &Path) -> Result<Problem> {
        Ok(self.actuators.apply(self.motion.apply(ProblemSource::read(path)?))?.validate()?)
    }

    pub fn options(&self, p: &Problem) -> SimOptions {
        let mut o = p.sim_options();
        o.seed = self.seed.unwrap_or(o.seed);
        o.t_end_s = self.t_end.unwrap_or(o.t_end_s);
        o.dt_s = self.dt.unwrap_or(o.dt_s);
        o.integrator = self.integrator.unwrap_or(o.integrator);
        o.adaptive.rtol = self.rtol.unwrap_or(o.adaptive.rtol);
        o.adaptive.atol = self.atol.unwrap_or(o.adaptive.atol);
        o
    }

    pub fn out_dir(&self, default: String) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from("out").join(default))
    }
}

pub fn vector_arg(name: &str, v: &[f64], n: usize, deg: bool) -> Result<Vec<f64>> {
    if v.len() != n {
        bail!("--{name}: got {} values, the model has {n} joints", v.len());
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        bail!("--{name}: value {} ({}) is not a finite number", i + 1, v[i]);
    }
    Ok(v.iter().map(|x| if deg { x.to_radians() } else { *x }).collect())
}

/// A problem file, or an OpenSim model converted in memory (`.osim`), with the actuators of
/// `actuators` applied.
pub fn load_problem(path: &Path, actuators: &ActuatorArgs) -> Result<Problem> {
    Ok(actuators.apply(ProblemSource::read(path)?)?.validate()?)
}
