//! How much help the actuators other than muscles gave (`summary.json` → `actuators`, of
//! `simulate` and of `static-opt`): per actuator its peak and RMS actuation, its share of the
//! generalized forces next to the muscles', and for residuals and reserves a verdict against
//! OpenSim's best-practice limits, so that a user sees at once whether the result is
//! trustworthy (spec gait.md §7).
//!
//! Shares: at every sample the muscles contribute `Σ_c |(RᵀΦ)_c|` and actuator `j`
//! contributes `Σ_c |d_jc f_j| = ‖d_j‖₁ |f_j|` (N·m or N) to the generalized forces; summed
//! over the samples, each contribution's fraction of the total is its `torque_share` (the
//! muscles' is `muscles_torque_share`), so the shares add up to 1. A walking model whose
//! residuals carry the body weight shows it here.

use crate::model::actuators::{floating_base, ActuatorMap, ActuatorRole};
use crate::model::rigid::Frames;
use crate::model::{Actuators, Tree};
use serde::{Deserialize, Serialize};

/// Peak residual force that OpenSim's documentation calls good (N): "Peak residual forces
/// should typically be less than 10–20 N" (OpenSim documentation, *Reserves and Residuals*,
/// simtk-confluence.stanford.edu/display/OpenSim/_reserves+and+residuals), and 0–10 N "good"
/// in Hicks, Uchida, Seth, Rajagopal & Delp, *Is my model good enough? Best practices for
/// verification and validation of musculoskeletal models and simulations of movement*,
/// J Biomech Eng 137(2):020905 (2015).
pub const RESIDUAL_FORCE_GOOD_N: f64 = 10.0;
/// Largest peak residual force still acceptable (N): 10–25 N "okay" in Hicks et al. (2015)
/// ([`RESIDUAL_FORCE_GOOD_N`]).
pub const RESIDUAL_FORCE_LIMIT_N: f64 = 25.0;
/// Largest peak residual moment still acceptable (N·m): "peak residual moments, less than
/// 75 Nm" (OpenSim documentation, *Reserves and Residuals*; Hicks et al. 2015).
pub const RESIDUAL_MOMENT_LIMIT_NM: f64 = 75.0;
/// Largest peak reserve as a fraction of the peak generalized force on its coordinate:
/// "Peak reserve actuator torques should typically be less than 10% of the peak joint
/// torque" (OpenSim documentation, *Reserves and Residuals*).
pub const RESERVE_LIMIT_FRACTION: f64 = 0.10;

/// An actuator's peak against its best-practice limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Within the "good" band (residual forces only).
    Good,
    /// Within the limit.
    Ok,
    /// Above the limit: the result leans on a non-physical force.
    Exceeds,
}

/// One actuator over a run or a motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActuatorSummary {
    /// Name.
    pub name: String,
    /// Residual force or moment, reserve, or another actuator.
    pub role: ActuatorRole,
    /// The unit of `peak`, `rms` and `limit`: `N` or `N·m`.
    pub unit: String,
    /// Largest `|f|` (in `unit`).
    pub peak: f64,
    /// RMS of `f` over the samples (in `unit`).
    pub rms: f64,
    /// Its share of the generalized forces (module docs).
    pub torque_share: f64,
    /// Reserves: the largest `|τ_c|` on its coordinate (in `unit`), muscles and actuators
    /// together.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate_peak: Option<f64>,
    /// The best-practice limit on `peak` (in `unit`; none for other actuators).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<f64>,
    /// `peak` against `limit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict>,
}

/// The actuators' part of a summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActuatorReport {
    /// Per actuator, in order.
    pub actuators: Vec<ActuatorSummary>,
    /// The muscles' share of the generalized forces (module docs).
    pub muscles_torque_share: f64,
}

/// Builds the [`ActuatorReport`] sample by sample (records of a run, frames of a motion):
/// running sums only.
#[derive(Clone, Debug)]
pub(crate) struct ActuatorAccumulator {
    tree: Tree,
    actuators: Actuators,
    map: ActuatorMap,
    frames: Frames<f64>,
    samples: usize,
    peak: Vec<f64>,
    sum_sq: Vec<f64>,
    contribution: Vec<f64>,
    muscle_contribution: f64,
    /// Largest `|τ_c|` per coordinate.
    coordinate_peak: Vec<f64>,
}

impl ActuatorAccumulator {
    /// For the actuators of a model with tree `tree`.
    pub fn new(tree: &Tree, actuators: &Actuators) -> Self {
        let (n, k) = (tree.dof(), actuators.len());
        ActuatorAccumulator {
            tree: tree.clone(),
            actuators: actuators.clone(),
            map: ActuatorMap::new(n, k),
            frames: Frames::default(),
            samples: 0,
            peak: vec![0.0; k],
            sum_sq: vec![0.0; k],
            contribution: vec![0.0; k],
            muscle_contribution: 0.0,
            coordinate_peak: vec![0.0; n],
        }
    }

    /// One sample at posture `q`: the actuations `f` (N·m or N) and the muscles' generalized
    /// force `RᵀΦ` (N·m or N per coordinate).
    pub fn add(&mut self, q: &[f64], f: &[f64], muscle_torque: &[f64]) {
        self.tree.frames_into(q, &mut self.frames);
        self.map.update(&self.actuators, &self.tree, &self.frames);
        self.samples += 1;
        for (j, x) in f.iter().enumerate() {
            self.peak[j] = self.peak[j].max(x.abs());
            self.sum_sq[j] += x * x;
            self.contribution[j] += self.map.d.column(j).iter().map(|d| (d * x).abs()).sum::<f64>();
        }
        for (c, tm) in muscle_torque.iter().enumerate() {
            self.muscle_contribution += tm.abs();
            let actuated: f64 = (0..f.len()).map(|j| self.map.d[(c, j)] * f[j]).sum();
            self.coordinate_peak[c] = self.coordinate_peak[c].max((tm + actuated).abs());
        }
    }

    /// The report of the samples so far.
    pub fn finish(&self) -> ActuatorReport {
        let total = self.muscle_contribution + self.contribution.iter().sum::<f64>();
        let share = |x: f64| if total > 0.0 { x / total } else { 0.0 };
        let base = floating_base(&self.tree);
        let samples = self.samples.max(1) as f64;
        let actuators = self
            .actuators
            .items
            .iter()
            .enumerate()
            .map(|(j, a)| {
                // With no muscle force at all (a model driven by its actuators alone, as
                // OpenSim's double pendulum) a joint's actuator is its motor, not a reserve.
                let role = match a.role(&self.tree, base.as_ref()) {
                    ActuatorRole::Reserve if self.muscle_contribution == 0.0 => ActuatorRole::Other,
                    role => role,
                };
                let peak = self.peak[j];
                let coordinate_peak = match (role, &a.kind) {
                    (ActuatorRole::Reserve, crate::model::ActuatorKind::Coordinate { coordinate }) => {
                        Some(self.coordinate_peak[*coordinate])
                    }
                    _ => None,
                };
                let (limit, verdict) = judge(role, peak, coordinate_peak);
                ActuatorSummary {
                    name: a.name.clone(),
                    role,
                    unit: a.unit(&self.tree).to_string(),
                    peak,
                    rms: (self.sum_sq[j] / samples).sqrt(),
                    torque_share: share(self.contribution[j]),
                    coordinate_peak,
                    limit,
                    verdict,
                }
            })
            .collect();
        ActuatorReport { actuators, muscles_torque_share: share(self.muscle_contribution) }
    }
}

/// The limit on an actuator's peak by its role and its verdict (module constants).
fn judge(role: ActuatorRole, peak: f64, coordinate_peak: Option<f64>) -> (Option<f64>, Option<Verdict>) {
    let within = |limit: f64| if peak <= limit { Verdict::Ok } else { Verdict::Exceeds };
    match role {
        ActuatorRole::ResidualForce => {
            let v = if peak <= RESIDUAL_FORCE_GOOD_N { Verdict::Good } else { within(RESIDUAL_FORCE_LIMIT_N) };
            (Some(RESIDUAL_FORCE_LIMIT_N), Some(v))
        }
        ActuatorRole::ResidualMoment => (Some(RESIDUAL_MOMENT_LIMIT_NM), Some(within(RESIDUAL_MOMENT_LIMIT_NM))),
        ActuatorRole::Reserve => {
            let limit = RESERVE_LIMIT_FRACTION * coordinate_peak.unwrap_or(0.0);
            (Some(limit), Some(within(limit)))
        }
        ActuatorRole::Other => (None, None),
    }
}

/// One warning line per residual or reserve above its best-practice limit, e.g.
/// `warning: residual FY: peak 712.4 N is above OpenSim's best-practice limit of 25 N for a
/// residual force`; `tag` names the run in a comparison.
pub fn warnings(report: &ActuatorReport, tag: Option<&str>) -> Vec<String> {
    let tag = tag.map_or(String::new(), |t| format!(" ({t})"));
    report
        .actuators
        .iter()
        .filter(|a| a.verdict == Some(Verdict::Exceeds))
        .map(|a| {
            let what = match a.role {
                ActuatorRole::ResidualForce => "a residual force",
                ActuatorRole::ResidualMoment => "a residual moment",
                _ => "a reserve",
            };
            let limit = a.limit.unwrap_or(f64::NAN);
            match a.coordinate_peak {
                Some(c) => format!(
                    "warning: reserve {}{tag}: peak {:.4} {u} is {:.1} % of its coordinate's peak {:.4} {u}, above OpenSim's best-practice limit of {:.0} % for {what}",
                    a.name,
                    a.peak,
                    if c > 0.0 { 100.0 * a.peak / c } else { f64::INFINITY },
                    c,
                    100.0 * RESERVE_LIMIT_FRACTION,
                    u = a.unit
                ),
                None => format!(
                    "warning: residual {}{tag}: peak {:.4} {u} is above OpenSim's best-practice limit of {limit} {u} for {what}",
                    a.name,
                    a.peak,
                    u = a.unit
                ),
            }
        })
        .collect()
}
