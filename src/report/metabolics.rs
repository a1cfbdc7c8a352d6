//! Metabolic cost along a static optimisation (issue 36): at every frame `k` of the motion,
//! each muscle's metabolic rate ([`crate::model::metabolics`]) in the frame's rigid-tendon
//! state, as OpenSim's static-optimisation-based metabolics assume:
//!
//! * excitation = activation = the frame's static-optimisation activation `a_k,i`;
//! * fibre length and velocity from the inextensible tendon at its slack length
//!   ([`rigid_tendon_fibre`]: `x = L(q_k) − L_slack`, `L_M`, `v_M = L̇ cos α`), the same
//!   `q_k`, `q̇_k` (the motion's quintic spline) and path geometry as the frame's solve;
//! * active fibre force `a F_max f_L f_V` (the static optimisation's force along the fibre),
//!   total fibre force = active + passive (parallel element and fibre damping).
//!
//! The result is a per-frame, per-muscle table with a `total` column (W, basal included),
//! which an output writer turns into `metabolics.sto`
//! ([`MetabolicsTable::labels`], [`MetabolicsTable::rows`]), and its summary
//! ([`MetabolicsSummary`]: time-averaged power, W and W/kg).

use crate::control::{Motion, ReferenceSample};
use crate::error::FieldError;
use crate::model::metabolics::{MetabolicModel, MetabolicsProbe, MuscleParameters, MuscleRates, MuscleState};
use crate::model::{Model, Workspace};
use crate::static_opt::along::MotionStaticOpt;
use crate::static_opt::rigid_tendon_fibre;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The label of the whole-body column of [`MetabolicsTable::labels`].
pub const TOTAL_COLUMN: &str = "total";

/// Metabolic rates per frame of a static optimisation along a motion.
#[derive(Clone, Debug, PartialEq)]
pub struct MetabolicsTable {
    /// The metabolic model (`umberger2010`, `bhargava2004`).
    pub model: &'static str,
    /// Muscle names (the columns before `total`).
    pub muscle_names: Vec<String>,
    /// Frame times (s).
    pub time: Vec<f64>,
    /// Per frame, each muscle's rate by part (W).
    pub muscles: Vec<Vec<MuscleRates>>,
    /// Per frame, the basal rate (W; 0 when off).
    pub basal_w: Vec<f64>,
    /// Per frame, the whole-body rate `B + Σ_i Ė_i` (W).
    pub total_w: Vec<f64>,
    /// The model's mass (kg) for W/kg.
    pub body_mass_kg: f64,
    /// Each muscle's mass as the probe uses it (kg).
    pub muscle_mass_kg: Vec<f64>,
}

/// What `summary.json` reports of a [`MetabolicsTable`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetabolicsSummary {
    /// The metabolic model.
    pub model: String,
    /// Frames.
    pub frames: usize,
    /// Time-averaged whole-body rate (W): the trapezoidal integral over the frames divided
    /// by their span (the value itself for one frame).
    pub mean_total_w: f64,
    /// `mean_total_w` per kg of body mass (W/kg).
    pub mean_total_w_per_kg: f64,
    /// Basal rate (W), in the totals.
    pub basal_w: f64,
    /// The largest whole-body rate of a frame (W).
    pub peak_total_w: f64,
    /// Muscle names.
    pub muscles: Vec<String>,
    /// Time-averaged rate per muscle (W).
    pub mean_muscle_w: Vec<f64>,
}

impl MetabolicsTable {
    /// The columns of `metabolics.sto`: the muscles, then [`TOTAL_COLUMN`].
    pub fn labels(&self) -> Vec<String> {
        let mut l = self.muscle_names.clone();
        l.push(TOTAL_COLUMN.to_string());
        l
    }

    /// One row per frame: each muscle's rate `Ė_i`, then the whole-body total (W).
    pub fn rows(&self) -> Vec<Vec<f64>> {
        self.muscles
            .iter()
            .zip(&self.total_w)
            .map(|(ms, t)| ms.iter().map(|m| m.total_w).chain(std::iter::once(*t)).collect())
            .collect()
    }

    /// The time average of `f(frame)` (trapezoidal rule; the value itself for one frame).
    fn mean(&self, f: impl Fn(usize) -> f64) -> f64 {
        let n = self.time.len();
        if n == 0 {
            return 0.0;
        }
        let span = self.time[n - 1] - self.time[0];
        if n == 1 || span <= 0.0 {
            return (0..n).map(&f).sum::<f64>() / n as f64;
        }
        (1..n).map(|k| 0.5 * (f(k - 1) + f(k)) * (self.time[k] - self.time[k - 1])).sum::<f64>() / span
    }

    /// The summary (time averages, peak).
    pub fn summary(&self) -> MetabolicsSummary {
        let mean_total_w = self.mean(|k| self.total_w[k]);
        MetabolicsSummary {
            model: self.model.to_string(),
            frames: self.time.len(),
            mean_total_w,
            mean_total_w_per_kg: mean_total_w / self.body_mass_kg,
            basal_w: self.basal_w.first().copied().unwrap_or(0.0),
            peak_total_w: self.total_w.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)),
            muscles: self.muscle_names.clone(),
            mean_muscle_w: (0..self.muscle_names.len()).map(|i| self.mean(|k| self.muscles[k][i].total_w)).collect(),
        }
    }
}

/// The muscle states of frame `k` of `so` (see the module docs) into `out`, after the
/// geometry of that frame is in `ws`.
fn frame_states(model: &Model, so: &MotionStaticOpt, k: usize, ws: &Workspace, out: &mut [MuscleState]) {
    for (i, (mu, x)) in model.muscles.iter().zip(out.iter_mut()).enumerate() {
        let h = &mu.hill;
        let fibre = rigid_tendon_fibre(h, ws.kin.length[i], ws.kin.length_rate[i]);
        let a = so.activation[k][i];
        let active = fibre.active_force_n(h, a);
        *x = MuscleState {
            excitation: a,
            activation: a,
            fibre_length_m: fibre.fibre_length_m,
            fibre_velocity_m_per_s: fibre.fibre_velocity_m_per_s,
            active_fibre_force_n: active,
            fibre_force_n: active + fibre.passive_force_n,
            active_force_length: fibre.force_length,
        };
    }
}

/// Each frame's metabolic rates of static optimisation `so` of `model` along `motion` (the
/// run of [`crate::static_opt::along::static_opt_along`]), with metabolic model `settings`
/// and per-muscle `parameters` (see [`MetabolicsProbe::for_model`]). The error is the
/// probe's: invalid settings or parameters, or a muscle without what the model needs.
///
/// # Panics
/// If `so` is not a run of `model` along `motion` (frames or muscles differ).
pub fn static_opt_metabolics(
    model: &Model,
    motion: &Motion,
    so: &MotionStaticOpt,
    settings: &MetabolicModel,
    parameters: &BTreeMap<String, MuscleParameters>,
) -> Result<MetabolicsTable, FieldError> {
    let probe = MetabolicsProbe::for_model(settings, model, parameters)?;
    let (n, m, frames) = (model.dof(), model.n_muscles(), so.time.len());
    assert!(
        so.muscle_names.len() == m && frames <= motion.time.len(),
        "a static optimisation of this model and motion"
    );
    let mut ws = Workspace::new(model);
    let mut sample = ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
    let mut states = vec![MuscleState::default(); m];
    let mut rates = probe.rates();
    let mut table = MetabolicsTable {
        model: settings.name(),
        muscle_names: so.muscle_names.clone(),
        time: so.time.clone(),
        muscles: Vec::with_capacity(frames),
        basal_w: Vec::with_capacity(frames),
        total_w: Vec::with_capacity(frames),
        body_mass_kg: probe.body_mass_kg(),
        muscle_mass_kg: probe.muscle_masses_kg(),
    };
    for k in 0..frames {
        // The frame's q, q̇ and geometry exactly as static optimisation's FrameSolver::solve.
        motion.sample_into(so.time[k] - motion.time[0], &mut sample);
        model.muscle_geometry_into(&sample.q, &sample.qd, &mut ws);
        frame_states(model, so, k, &ws, &mut states);
        probe.evaluate_into(&states, &mut rates);
        table.muscles.push(rates.muscles.clone());
        table.basal_w.push(rates.basal_w);
        table.total_w.push(rates.total_w);
    }
    Ok(table)
}

/// What a tool is asked to compute (`--metabolics`, Python's `metabolics=`).
#[derive(Clone, Debug, PartialEq)]
pub enum MetabolicsRequest {
    /// Nothing asked: Umberger 2010 with OpenSim's defaults where every muscle has what it
    /// needs, else nothing (with a note).
    Default,
    /// This model, or an error when a muscle lacks what it needs.
    Named(MetabolicModel),
    /// No metabolics (`none`).
    Off,
}

impl MetabolicsRequest {
    /// The request a name makes: `umberger2010`, `bhargava2004` or `none` (`None`: the
    /// default). The error's field is `field`.
    pub fn parse(name: Option<&str>, field: &str) -> Result<Self, FieldError> {
        use crate::model::metabolics::{Bhargava2004, Umberger2010};
        Ok(match name {
            None => MetabolicsRequest::Default,
            Some("umberger2010") => MetabolicsRequest::Named(MetabolicModel::Umberger2010(Umberger2010::default())),
            Some("bhargava2004") => MetabolicsRequest::Named(MetabolicModel::Bhargava2004(Bhargava2004::default())),
            Some("none") => MetabolicsRequest::Off,
            Some(other) => {
                return Err(FieldError::new(
                    field,
                    format!("unknown metabolic model `{other}` (umberger2010, bhargava2004 or none)"),
                ))
            }
        })
    }

    /// The metabolics of static optimisation `so` along `motion` for this request (each
    /// muscle's own parameters), and a note when the default was skipped. The error names
    /// what a named model lacks.
    pub fn static_opt(
        &self,
        model: &Model,
        motion: &Motion,
        so: &MotionStaticOpt,
    ) -> Result<(Option<MetabolicsTable>, Option<String>), FieldError> {
        let none = BTreeMap::new();
        match self {
            MetabolicsRequest::Off => Ok((None, None)),
            MetabolicsRequest::Named(m) => static_opt_metabolics(model, motion, so, m, &none)
                .map(|t| (Some(t), None))
                .map_err(|FieldError { field, reason }| FieldError::new(format!("{}: {field}", m.name()), reason)),
            MetabolicsRequest::Default => {
                let m = MetabolicModel::default();
                match static_opt_metabolics(model, motion, so, &m, &none) {
                    Ok(t) => Ok((Some(t), None)),
                    Err(FieldError { field, reason }) => {
                        Ok((None, Some(format!("warning: no metabolics ({}: {field}: {reason})", m.name()))))
                    }
                }
            }
        }
    }
}
