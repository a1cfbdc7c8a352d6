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

/// The muscle states of frame `k` of `so` (see the module docs) into `out`, from the path
/// lengths and rates of that frame's geometry pass.
fn frame_states(model: &Model, so: &MotionStaticOpt, k: usize, out: &mut [MuscleState]) {
    let (length, rate) = (&so.muscle_length_m[k], &so.muscle_length_rate_m_s[k]);
    for (i, (mu, x)) in model.muscles.iter().zip(out.iter_mut()).enumerate() {
        let h = &mu.hill;
        let fibre = rigid_tendon_fibre(h, length[i], rate[i]);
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

/// Each frame's metabolic rates of static optimisation `so` of `model` (the run of
/// [`crate::static_opt::along::static_opt_along`], whose path lengths and rates it reuses),
/// with metabolic model `settings` and per-muscle `parameters` (see
/// [`MetabolicsProbe::for_model`]). The error is the probe's: invalid settings or parameters,
/// or a muscle without what the model needs.
///
/// # Panics
/// If `so` is not a run of `model` (its muscles differ).
pub fn static_opt_metabolics(
    model: &Model,
    so: &MotionStaticOpt,
    settings: &MetabolicModel,
    parameters: &BTreeMap<String, MuscleParameters>,
) -> Result<MetabolicsTable, FieldError> {
    let probe = MetabolicsProbe::for_model(settings, model, parameters)?;
    let (m, frames) = (model.n_muscles(), so.time.len());
    assert!(so.muscle_names.len() == m, "a static optimisation of this model");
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
        frame_states(model, so, k, &mut states);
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

    /// The metabolics of static optimisation `so` for this request (each muscle's own
    /// parameters), and a note when the default was skipped. The error names what a named
    /// model lacks.
    pub fn static_opt(
        &self,
        model: &Model,
        so: &MotionStaticOpt,
    ) -> Result<(Option<MetabolicsTable>, Option<String>), FieldError> {
        let none = BTreeMap::new();
        match self {
            MetabolicsRequest::Off => Ok((None, None)),
            MetabolicsRequest::Named(m) => static_opt_metabolics(model, so, m, &none)
                .map(|t| (Some(t), None))
                .map_err(|FieldError { field, reason }| FieldError::new(format!("{}: {field}", m.name()), reason)),
            MetabolicsRequest::Default => {
                let m = MetabolicModel::default();
                match static_opt_metabolics(model, so, &m, &none) {
                    Ok(t) => Ok((Some(t), None)),
                    Err(FieldError { field, reason }) => {
                        Ok((None, Some(format!("warning: no metabolics ({}: {field}: {reason})", m.name()))))
                    }
                }
            }
        }
    }
}

/// OpenSim's first-order activation dynamics time constants (activation, deactivation; s)
/// of a muscle family's defaults: `Thelen2003Muscle` 15 ms / 50 ms, `Schutte1993Muscle_Deprecated`
/// 11 ms / 68 ms (its own dynamics at full excitation and at rest),
/// `DeGrooteFregly2016Muscle` 15 ms / 60 ms, and `MuscleFirstOrderActivationDynamicModel`'s
/// 10 ms / 40 ms (`Millard2012EquilibriumMuscle`; also taken for the authors' family).
pub fn activation_time_constants_s(family: crate::model::CurveFamily) -> (f64, f64) {
    use crate::model::CurveFamily;
    match family {
        CurveFamily::Thelen2003 => (0.015, 0.050),
        CurveFamily::DeGroote2016 => (0.015, 0.060),
        // Schutte's own dynamics at OpenSim's default constants (its curves' docs).
        CurveFamily::Schutte1993 => crate::model::curves::Schutte1993Params::default().activation_time_constants_s(),
        _ => (0.010, 0.040),
    }
}

/// The excitation `e` that makes activation `a` change at `ȧ` (1/s) under first-order
/// activation dynamics (Thelen 2003, J Biomech Eng 125:70–77, Eqs. 1–2, as OpenSim writes
/// them): `ȧ = (e − a) / τ` with `τ = τ_a (0.5 + 1.5 a)` when `e > a` and
/// `τ = τ_d / (0.5 + 1.5 a)` otherwise, so `e = a + ȧ τ` with `τ` chosen by the sign of `ȧ`;
/// clamped to `[0, 1]`.
pub fn excitation_from_activation(a: f64, a_rate: f64, (tau_act_s, tau_deact_s): (f64, f64)) -> f64 {
    let a = a.clamp(0.0, 1.0);
    let tau = if a_rate > 0.0 { tau_act_s * (0.5 + 1.5 * a) } else { tau_deact_s / (0.5 + 1.5 * a) };
    (a + a_rate * tau).clamp(0.0, 1.0)
}

/// One record of a closed-loop run, as the metabolics of the run read it.
#[derive(Clone, Debug, Default)]
struct RunSample {
    t: f64,
    q: Vec<f64>,
    tendon_m: Vec<f64>,
    shortening_m_s: Vec<f64>,
    activation: Vec<f64>,
}

/// Metabolic rates along a closed-loop run (`sinew simulate`), record by record:
///
/// * activation `a` = the run's estimated activation, clamped to `[0, 1]`;
/// * excitation recovered from the activation dynamics ([`excitation_from_activation`] with
///   the family's time constants, [`activation_time_constants_s`]) with `ȧ` by central
///   differences of the records (one-sided at the ends): the run controls shortening rates,
///   not excitations, and this is the excitation a first-order model needs to follow `a`;
/// * the fibre in its own state: contractile length `x = L(q) − L_T` (the run's tendon
///   length), its rate `ẋ = −u` (the run's shortening rate), fibre length, velocity and
///   forces from the same fixed-width pennation as static optimisation's.
///
/// Each record's rates come out once the next record is known ([`RunMetabolics::push`]),
/// the last at [`RunMetabolics::finish`]; memory does not grow with the run.
pub struct RunMetabolics<'a> {
    model: &'a Model,
    probe: MetabolicsProbe,
    name: &'static str,
    taus: Vec<(f64, f64)>,
    ws: Workspace,
    window: Vec<RunSample>,
    states: Vec<MuscleState>,
    rates: crate::model::metabolics::MetabolicRates,
    frames: usize,
    first_t: f64,
    last: Option<(f64, f64, Vec<f64>)>,
    integral_total: f64,
    integral_muscles: Vec<f64>,
    sum_total: f64,
    sum_muscles: Vec<f64>,
    peak_total_w: f64,
}

impl<'a> RunMetabolics<'a> {
    /// The metabolics of a run of `model` with metabolic model `settings` (each muscle's own
    /// parameters); the error names what a muscle lacks.
    pub fn new(model: &'a Model, settings: &MetabolicModel) -> Result<Self, FieldError> {
        let probe = MetabolicsProbe::for_model(settings, model, &BTreeMap::new())?;
        let m = model.n_muscles();
        let rates = probe.rates();
        Ok(RunMetabolics {
            model,
            probe,
            name: settings.name(),
            taus: model.muscles.iter().map(|mu| activation_time_constants_s(mu.hill.family())).collect(),
            ws: Workspace::new(model),
            window: Vec::with_capacity(3),
            states: vec![MuscleState::default(); m],
            rates,
            frames: 0,
            first_t: 0.0,
            last: None,
            integral_total: 0.0,
            integral_muscles: vec![0.0; m],
            sum_total: 0.0,
            sum_muscles: vec![0.0; m],
            peak_total_w: f64::NEG_INFINITY,
        })
    }

    /// The metabolic model's name.
    pub(crate) fn model_name(&self) -> &'static str {
        self.name
    }

    /// Muscle names (the columns of [`RunMetabolics::row`] before the total).
    pub fn muscle_names(&self) -> Vec<String> {
        self.model.muscles.iter().map(|m| m.name.clone()).collect()
    }

    /// Add a record (time, q, tendon lengths, shortening rates, activations); returns the
    /// time of the record before it once its rates are known ([`RunMetabolics::row`]).
    pub fn push(
        &mut self,
        t: f64,
        q: &[f64],
        tendon_m: &[f64],
        shortening_m_s: &[f64],
        activation: &[f64],
    ) -> Option<f64> {
        let mut s = if self.window.len() == 3 { self.window.remove(0) } else { RunSample::default() };
        s.t = t;
        s.q.clear();
        s.q.extend_from_slice(q);
        s.tendon_m.clear();
        s.tendon_m.extend_from_slice(tendon_m);
        s.shortening_m_s.clear();
        s.shortening_m_s.extend_from_slice(shortening_m_s);
        s.activation.clear();
        s.activation.extend_from_slice(activation);
        self.window.push(s);
        match self.window.len() {
            1 => None,
            2 => Some(self.evaluate(0, 0, 1)),
            _ => Some(self.evaluate(1, 0, 2)),
        }
    }

    /// After the last record: its time once its rates are known (backward difference).
    pub fn finish(&mut self) -> Option<f64> {
        let n = self.window.len();
        match n {
            0 => None,
            1 => Some(self.evaluate(0, 0, 0)),
            _ => Some(self.evaluate(n - 1, n - 2, n - 1)),
        }
    }

    /// The last evaluated record: each muscle's rate, then the whole-body total (W).
    pub fn row(&self) -> impl Iterator<Item = f64> + '_ {
        self.rates.muscles.iter().map(|m| m.total_w).chain(std::iter::once(self.rates.total_w))
    }

    /// Rates of window sample `k`, with `ȧ` from samples `lo` and `hi`.
    fn evaluate(&mut self, k: usize, lo: usize, hi: usize) -> f64 {
        let (s, a, b) = (&self.window[k], &self.window[lo], &self.window[hi]);
        let dt = b.t - a.t;
        self.model.muscle_lengths_into(&s.q, &mut self.ws);
        for (i, (mu, x)) in self.model.muscles.iter().zip(self.states.iter_mut()).enumerate() {
            let h = &mu.hill;
            let act = s.activation[i].clamp(0.0, 1.0);
            let rate =
                if dt > 0.0 { (b.activation[i].clamp(0.0, 1.0) - a.activation[i].clamp(0.0, 1.0)) / dt } else { 0.0 };
            // The fibre at its contractile length x = L − L_T and rate ẋ = −u (the rigid-tendon
            // helper's geometry at a "path length" x + L_slack).
            let contractile = self.ws.kin.length[i] - s.tendon_m[i];
            let fibre = rigid_tendon_fibre(h, contractile + h.l_slack, -s.shortening_m_s[i]);
            let active = fibre.active_force_n(h, act);
            *x = MuscleState {
                excitation: excitation_from_activation(act, rate, self.taus[i]),
                activation: act,
                fibre_length_m: fibre.fibre_length_m,
                fibre_velocity_m_per_s: fibre.fibre_velocity_m_per_s,
                active_fibre_force_n: active,
                fibre_force_n: active + fibre.passive_force_n,
                active_force_length: fibre.force_length,
            };
        }
        self.probe.evaluate_into(&self.states, &mut self.rates);
        let t = s.t;
        let total = self.rates.total_w;
        let mut last = self.last.take().unwrap_or_else(|| (t, total, vec![0.0; self.rates.muscles.len()]));
        if self.frames > 0 {
            let h = t - last.0;
            self.integral_total += 0.5 * (total + last.1) * h;
            for ((acc, prev), m) in self.integral_muscles.iter_mut().zip(&last.2).zip(&self.rates.muscles) {
                *acc += 0.5 * (m.total_w + prev) * h;
            }
        } else {
            self.first_t = t;
        }
        self.sum_total += total;
        for ((acc, prev), m) in self.sum_muscles.iter_mut().zip(last.2.iter_mut()).zip(&self.rates.muscles) {
            *acc += m.total_w;
            *prev = m.total_w;
        }
        (last.0, last.1) = (t, total);
        self.peak_total_w = self.peak_total_w.max(total);
        self.frames += 1;
        self.last = Some(last);
        t
    }

    /// The time averages over the evaluated records (trapezoidal; the mean of the values for
    /// a single record), the peak and the basal rate.
    pub fn summary(&self) -> MetabolicsSummary {
        let span = self.last.as_ref().map_or(0.0, |l| l.0 - self.first_t);
        let n = self.frames.max(1) as f64;
        let (mean_total_w, mean_muscle_w) = if span > 0.0 {
            (self.integral_total / span, self.integral_muscles.iter().map(|x| x / span).collect())
        } else {
            (self.sum_total / n, self.sum_muscles.iter().map(|x| x / n).collect())
        };
        MetabolicsSummary {
            model: self.name.to_string(),
            frames: self.frames,
            mean_total_w,
            mean_total_w_per_kg: mean_total_w / self.probe.body_mass_kg(),
            basal_w: self.rates.basal_w,
            peak_total_w: self.peak_total_w,
            muscles: self.muscle_names(),
            mean_muscle_w,
        }
    }
}

impl MetabolicsRequest {
    /// The run metabolics of this request for `model` (`None` for `none`, and for the default
    /// when a muscle lacks what it needs, with a note); the error names what a named model
    /// lacks.
    pub fn run<'a>(&self, model: &'a Model) -> Result<(Option<RunMetabolics<'a>>, Option<String>), FieldError> {
        match self {
            MetabolicsRequest::Off => Ok((None, None)),
            MetabolicsRequest::Named(m) => RunMetabolics::new(model, m)
                .map(|r| (Some(r), None))
                .map_err(|FieldError { field, reason }| FieldError::new(format!("{}: {field}", m.name()), reason)),
            MetabolicsRequest::Default => {
                let m = MetabolicModel::default();
                match RunMetabolics::new(model, &m) {
                    Ok(r) => Ok((Some(r), None)),
                    Err(FieldError { field, reason }) => {
                        Ok((None, Some(format!("warning: no metabolics ({}: {field}: {reason})", m.name()))))
                    }
                }
            }
        }
    }
}
