//! Flags shared by several commands, and the argument parsers.

use anyhow::{bail, Result};
use sinew::io::problem::{ActuatorPatch, ClosedLoopPreparation, PatchError, ProblemSource};
use sinew::model::MotionType;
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
    /// Duration (s); along a motion, the final time in the motion's own clock (OpenSim's
    /// final time: the run ends at the last frame at or before it).
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Along a motion: the initial time in the motion's own clock (OpenSim's initial time: the
    /// run starts at the last frame at or before it). Default: the motion's first sample.
    #[arg(long, allow_hyphen_values = true)]
    pub t_start: Option<f64>,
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
    pub loads: LoadArgs,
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

/// `--external-loads FILE.xml [--loads-lowpass-hz F]`: OpenSim's ExternalLoads (ground
/// reactions) join the problem's loads.
#[derive(clap::Args, Clone, Default)]
pub struct LoadArgs {
    /// OpenSim ExternalLoads file (e.g. ground reactions): its ExternalForces join the
    /// problem's loads, known to the controller (replaces the problem file's `external_loads`).
    #[arg(long, value_name = "FILE.xml")]
    pub external_loads: Option<PathBuf>,
    /// Low-pass the ExternalLoads' data at this cut-off (Hz) before the splines. OpenSim applies
    /// the loads as measured; a closed loop needs a smooth load rate, and the coordinates'
    /// cut-off (e.g. 6) for both avoids impact artefacts.
    #[arg(long, value_name = "F")]
    pub loads_lowpass_hz: Option<f64>,
}

impl LoadArgs {
    /// The source with the ExternalLoads applied, or as it is.
    pub fn apply(&self, source: ProblemSource) -> ProblemSource {
        if self.external_loads.is_none() && self.loads_lowpass_hz.is_none() {
            return source;
        }
        source.with_external_loads(self.external_loads.as_deref(), self.loads_lowpass_hz)
    }
}

/// `--t-start S --t-end S` on a motion: OpenSim's initial and final time, patched into the
/// motion reference's window (`None`: the reference is not a motion).
pub fn with_window(source: ProblemSource, t_start: Option<f64>, t_end: Option<f64>) -> Result<ProblemSource> {
    if t_start.is_none() && t_end.is_none() {
        return Ok(source);
    }
    match sinew::io::problem::with_window(&source.file, t_start, t_end) {
        Some(file) => Ok(ProblemSource { file, path: source.path }),
        None => bail!("--t-start: applies to a motion (give one with --motion)"),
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
    /// The problem at `path` with the motion, the ExternalLoads, (along a motion) the window and
    /// the actuators applied, prepared for a closed loop along its motion
    /// ([`ProblemSource::for_closed_loop`]: what it chose is returned), validated once.
    pub fn load(&self, path: &Path) -> Result<(Problem, ClosedLoopPreparation)> {
        let source = self.loads.apply(self.motion.apply(ProblemSource::read(path)?));
        let on_motion = matches!(source.file.reference, sinew::io::problem::ReferenceSpec::Motion { .. });
        let source = if on_motion { with_window(source, self.t_start, self.t_end)? } else { source };
        if !on_motion && self.t_start.is_some() {
            bail!("--t-start: applies to a motion (give one with --motion)");
        }
        let (source, prep) = self.actuators.apply(source)?.for_closed_loop();
        Ok((source.validate()?, prep))
    }

    pub fn options(&self, p: &Problem) -> SimOptions {
        let mut o = p.sim_options();
        o.seed = self.seed.unwrap_or(o.seed);
        // Along a motion `--t-end` is the window's end, already in the problem's run length.
        if p.reference.motion().is_none() {
            o.t_end_s = self.t_end.unwrap_or(o.t_end_s);
        }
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

/// A state vector argument, one finite value per coordinate of type `types[k]`: in the
/// model's units (rad, m), or with `deg` in display units (degrees for a rotational
/// coordinate, metres for a translational one, as an OpenSim file `inDegrees=yes`).
pub fn vector_arg(name: &str, v: &[f64], types: &[MotionType], deg: bool) -> Result<Vec<f64>> {
    let n = types.len();
    if v.len() != n {
        bail!("--{name}: got {} values, the model has {n} joints", v.len());
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        bail!("--{name}: value {} ({}) is not a finite number", i + 1, v[i]);
    }
    Ok(v.iter().zip(types).map(|(x, t)| if deg { t.from_display(*x) } else { *x }).collect())
}

/// A problem file, or an OpenSim model converted in memory (`.osim`), with the ExternalLoads
/// of `loads` and the actuators of `actuators` applied.
pub fn load_problem(path: &Path, loads: &LoadArgs, actuators: &ActuatorArgs) -> Result<Problem> {
    Ok(actuators.apply(loads.apply(ProblemSource::read(path)?))?.validate()?)
}

/// `--motion FILE [--lowpass-hz F] [--t-start S] [--t-end S] [--external-loads FILE.xml]`: what
/// the commands along a motion (static-opt, inverse-dynamics) read before the one validation.
#[derive(clap::Args, Clone)]
pub struct MotionOn {
    /// Motion (.mot/.sto, or CSV with a header), columns matched by coordinate name.
    #[arg(long)]
    pub motion: PathBuf,
    /// Zero-phase Butterworth low-pass of the motion (cut-off in Hz, e.g. 6), as OpenSim's tools.
    #[arg(long)]
    pub lowpass_hz: Option<f64>,
    /// Initial time (s, the motion's clock; OpenSim's): the first frame is the last one at or
    /// before it.
    #[arg(long, allow_hyphen_values = true)]
    pub t_start: Option<f64>,
    /// Final time (s): the last frame is the last one at or before it.
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    #[command(flatten)]
    pub loads: LoadArgs,
}

impl MotionOn {
    /// The problem at `problem` along this motion with the actuators of `actuators`
    /// (static-opt's; inverse dynamics takes none), validated once.
    pub fn load(&self, problem: &Path, actuators: &ActuatorArgs) -> Result<Problem> {
        let source = ProblemSource::read(problem)?.with_motion(&self.motion, self.lowpass_hz);
        let source = with_window(self.loads.apply(source), self.t_start, self.t_end)?;
        Ok(actuators.apply(source)?.validate()?)
    }
}
