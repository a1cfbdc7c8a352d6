//! Problem files: the JSON schema ([`schema`]) and its validation into a [`Problem`], one
//! section per file: the tree (`tree.rs`), the muscles (`muscles.rs`), the per-muscle
//! resolver maps (`settings.rs`), the reference (`reference.rs`) and the loads
//! ([`crate::io::loads`]).
//!
//! Validation happens once, here, at the boundary; every error names the file, the field
//! path and the reason. Inside the library the data can be trusted.

mod actuated;
mod checks;
mod muscles;
mod reference;
pub mod schema;
mod settings;
mod tracking;
mod tree;

use crate::control::Backstepping;
use crate::error::Result;
use crate::io::{parse_json, read_text};
use crate::model::Model;
use crate::problem::Problem;
use crate::sim::InitialPosture;
pub use actuated::{ActuatorPatch, PatchError};
pub(crate) use checks::body_fixed_xyz;
use checks::{check_path_component, Ctx};
pub use reference::{with_motion, with_window};
pub use schema::{ProblemFile, ReferenceSpec};
use std::path::{Path, PathBuf};
pub use tracking::ClosedLoopPreparation;
pub(crate) use tree::motion_types;

/// Largest accepted half-width of the random initial posture (deg): a full turn either way.
pub const MAX_SPREAD_DEG: f64 = 180.0;

/// A problem as read from disk, before validation: its file form and the file it came from
/// (a problem file, or an OpenSim model converted in memory). Overrides that replace part of
/// the problem (a motion as the reference) patch the file form, which is then validated once.
#[derive(Clone, Debug)]
pub struct ProblemSource {
    /// The file form.
    pub file: ProblemFile,
    /// The file it came from (names it in errors, anchors relative paths).
    pub path: PathBuf,
}

impl ProblemSource {
    /// Read a problem file, or an OpenSim model (`.osim`) converted in memory with the default
    /// import options.
    pub fn read(path: &Path) -> Result<ProblemSource> {
        let file = if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("osim")) {
            crate::io::osim::import_file(path, &crate::io::osim::ImportOptions::default())?.problem
        } else {
            parse_json(&read_text(path)?, path)?
        };
        Ok(ProblemSource { file, path: path.to_path_buf() })
    }

    /// The source with the motion at `motion` as its reference ([`with_motion`]).
    pub fn with_motion(self, motion: &Path, lowpass_hz: Option<f64>) -> ProblemSource {
        ProblemSource { file: with_motion(&self.file, motion, lowpass_hz), path: self.path }
    }

    /// The source with the ExternalLoads file `xml` (a path as given on the command line,
    /// relative to the working directory; replacing the file's) and, if given, the low-pass of
    /// its data ([`with_external_loads`]).
    pub fn with_external_loads(self, xml: Option<&Path>, lowpass_hz: Option<f64>) -> ProblemSource {
        ProblemSource { file: with_external_loads(&self.file, xml, lowpass_hz), path: self.path }
    }

    /// Validate into a problem.
    pub fn validate(&self) -> Result<Problem> {
        Problem::from_parsed(&self.file, &self.path)
    }
}

impl Problem {
    /// Load and validate a problem file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Problem> {
        let path = path.as_ref();
        let text = read_text(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parse and validate JSON text; `path` names it in errors and anchors relative paths.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Problem> {
        let file: ProblemFile = parse_json(text, path)?;
        Self::from_parsed(&file, path)
    }

    /// Validate an already parsed file: the one validation path of every problem (a study
    /// variant is a patch of the file form validated here once).
    pub fn from_parsed(file: &ProblemFile, path: &Path) -> Result<Problem> {
        let cx = Ctx { path };
        check_path_component(&cx, "name", &file.name)?;
        let parts = tree::validate(&cx, file)?;
        let muscles = muscles::validate(&cx, file, &parts)?;
        let joints = tree::joint_frames(&cx, file, &parts)?;
        let model = Model { name: file.name.clone(), tree: parts.tree, muscles, joints };
        let n = model.dof();
        let controller = Backstepping::new(&file.controller, n).map_err(|e| e.in_file(cx.path))?;
        let (reference, mut inputs) = reference::validate(&cx, &file.reference, &model)?;
        let initial = validate_initial(&cx, file, n)?;
        file.resolver.validate().map_err(|e| e.within("resolver").in_file(cx.path))?;
        let (weights, recruitment, limits) = settings::resolver_vectors(&cx, &model, &file.resolver)?;
        if !file.resolver.kind.supports_recruitment() && recruitment.iter().any(|c| *c != 0.0) {
            return Err(cx.err(
                "resolver.recruitment",
                format!(
                    "recruitment terms need a QP resolver; the `{}` resolver has no linear term and would ignore them",
                    file.resolver.kind
                ),
            ));
        }
        file.simulation.validate().map_err(|e| e.within("simulation").in_file(cx.path))?;
        let (loads, load_tables, notes) = validate_loads(&cx, file, &model, &reference)?;
        inputs.extend(load_tables);
        let muscle_names: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
        let actuators = crate::io::actuators::validate(&file.actuators, &model.tree, &muscle_names, path)?;
        let default_q = parts.coords.defaults(file);
        Ok(Problem {
            path: path.to_path_buf(),
            name: file.name.clone(),
            model,
            controller_settings: file.controller.clone(),
            controller,
            reference,
            initial,
            resolver: file.resolver.clone(),
            weights,
            recruitment,
            limits,
            simulation: file.simulation.clone(),
            static_opt: file.static_optimization.clone(),
            inputs,
            loads,
            actuators,
            default_q,
            notes,
        })
    }
}

/// `file` with the ExternalLoads file `xml` (made absolute against the working directory) and
/// the low-pass of its data, each where given.
pub fn with_external_loads(file: &ProblemFile, xml: Option<&Path>, lowpass_hz: Option<f64>) -> ProblemFile {
    let mut f = file.clone();
    if let Some(x) = xml {
        f.external_loads = Some(std::path::absolute(x).unwrap_or_else(|_| x.to_path_buf()));
    }
    f.external_loads_lowpass_hz = lowpass_hz.or(f.external_loads_lowpass_hz);
    f
}

/// The `loads` list and the ExternalLoads file's forces (its data must cover a motion
/// reference's frames, on whose clock they are), the files read and notes for the user.
fn validate_loads(
    cx: &Ctx,
    file: &ProblemFile,
    model: &Model,
    reference: &crate::control::Reference,
) -> Result<(crate::model::Loads, Vec<PathBuf>, Vec<String>)> {
    use crate::io::loads::LoadContext;
    let ctx = match reference.motion() {
        Some(m) => LoadContext { window: Some(m.span()), time_offset_s: m.time[0] },
        None => LoadContext::default(),
    };
    let (mut loads, mut files) = crate::io::loads::validate(&file.loads, &model.tree, cx.path, &ctx)?;
    let mut notes = Vec::new();
    match (&file.external_loads, file.external_loads_lowpass_hz) {
        (Some(xml), hz) => {
            let dir = cx.path.parent().unwrap_or(Path::new("."));
            let x = crate::io::external_loads::read_external_loads(&dir.join(xml), dir)?;
            files.push(x.path.clone());
            files.extend(crate::io::loads::validate_external(&x, &model.tree, &ctx, hz, &mut loads)?);
            notes.extend(x.notes);
        }
        (None, Some(_)) => {
            return Err(cx.err(
                "external_loads_lowpass_hz",
                "filters the data of an ExternalLoads file: give `external_loads` (or --external-loads) too",
            ))
        }
        (None, None) => {}
    }
    Ok((loads, files, notes))
}

/// The initial posture rule of `file` for `n` coordinates: a motion starts on its first
/// frame unless the file says otherwise (the default random start around the target makes
/// no sense for a measured motion).
fn validate_initial(cx: &Ctx, file: &ProblemFile, n: usize) -> Result<InitialPosture> {
    let initial = match (&file.reference, &file.initial_state) {
        (ReferenceSpec::Motion { .. }, i) if *i == InitialPosture::default() => InitialPosture::OnReference {},
        (_, i) => i.clone(),
    };
    match &file.initial_state {
        InitialPosture::Fixed { q_deg } => {
            if q_deg.len() != n {
                return Err(
                    cx.err("initial_state.q_deg", format!("has {} values, the model has {n} coordinates", q_deg.len()))
                );
            }
            for (k, x) in q_deg.iter().enumerate() {
                cx.finite(&format!("initial_state.q_deg[{k}]"), *x)?;
            }
        }
        InitialPosture::RandomAroundTarget { spread_deg, spread_m } => {
            if !(spread_deg.is_finite() && *spread_deg >= 0.0 && *spread_deg <= MAX_SPREAD_DEG) {
                return Err(cx.err(
                    "initial_state.spread_deg",
                    format!("must be finite and in [0, {MAX_SPREAD_DEG}], got {spread_deg}"),
                ));
            }
            if !(spread_m.is_finite() && *spread_m >= 0.0) {
                return Err(cx.err("initial_state.spread_m", format!("must be finite and ≥ 0, got {spread_m}")));
            }
        }
        InitialPosture::ReferenceStart {} | InitialPosture::OnReference {} => {}
    }
    Ok(initial)
}
