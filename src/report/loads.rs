//! Per-load totals of a run (`summary.json` → `loads`): the work the machine did, its peak
//! forces and, for a point load the controller does not know, how far the point strayed
//! from the path it follows without that load.
//!
//! The work is `W = ∫ q̇ᵀ τ_ℓ dt` (J; for a point load `∫ Fᵀ ẋ_p dt`), by the trapezoidal
//! rule over the records (one per step). Positive: the machine put energy into the body.

use crate::model::Loads;
use crate::sim::StepRecord;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The totals of one load.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LoadSummary {
    /// Name.
    pub name: String,
    /// Kind (`joint_torque`, …).
    pub kind: String,
    /// Known to the controller.
    pub known: bool,
    /// Work done by the machine on the body `∫ q̇ᵀ τ_ℓ dt` (J).
    pub work_j: f64,
    /// Largest |power| `|q̇ᵀ τ_ℓ|` (W).
    pub peak_power_w: f64,
    /// Largest generalized force on any coordinate, `max |τ_ℓ,c|` (N·m).
    pub peak_generalized_force_nm: f64,
    /// Point loads: largest world force `max ‖F‖` (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_force_n: Option<f64>,
    /// Unknown point loads: largest distance of the point from its path in the same run
    /// without the unknown loads (m), and when (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_deviation_m: Option<f64>,
    /// Time of the largest deviation (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_deviation_t_s: Option<f64>,
}

/// Builds the [`LoadSummary`]s from the records of a run.
#[derive(Clone, Debug, Default)]
pub(crate) struct LoadAccumulator {
    n: usize,
    dt: f64,
    layout: Vec<(usize, usize, Option<usize>)>,
    sums: Vec<LoadSummary>,
    prev_power: Vec<Option<f64>>,
    nominal: Vec<Option<Vec<Vector3<f64>>>>,
    record: usize,
}

impl LoadAccumulator {
    /// For the loads of a run on `n` coordinates with step `dt` (s).
    pub fn new(loads: &Loads, n: usize, dt: f64) -> Self {
        LoadAccumulator {
            n,
            dt,
            layout: loads.layout(n),
            sums: loads
                .items
                .iter()
                .map(|l| LoadSummary {
                    name: l.name.clone(),
                    kind: l.kind.name().into(),
                    known: l.known,
                    work_j: 0.0,
                    peak_power_w: 0.0,
                    peak_generalized_force_nm: 0.0,
                    peak_force_n: l.has_point_columns().then_some(0.0),
                    max_deviation_m: None,
                    max_deviation_t_s: None,
                })
                .collect(),
            prev_power: vec![None; loads.items.len()],
            nominal: vec![None; loads.items.len()],
            record: 0,
        }
    }

    /// The points' paths without the unknown loads, one position per record, per load
    /// (`None` for loads without one), from [`crate::run::simulate::nominal_point_paths`].
    pub fn with_nominal_paths(mut self, paths: Vec<Option<Vec<Vector3<f64>>>>) -> Self {
        for (i, p) in paths.into_iter().enumerate() {
            if i < self.sums.len() && p.is_some() {
                self.sums[i].max_deviation_m = Some(0.0);
                self.sums[i].max_deviation_t_s = Some(0.0);
                self.nominal[i] = p;
            }
        }
        self
    }

    /// Account one record.
    pub fn add(&mut self, r: &StepRecord) {
        if r.loads.is_empty() {
            return;
        }
        for (i, &(start, power_at, point_at)) in self.layout.iter().enumerate() {
            let s = &mut self.sums[i];
            let power = r.loads[power_at];
            if let Some(prev) = self.prev_power[i] {
                s.work_j += 0.5 * (prev + power) * self.dt;
            }
            self.prev_power[i] = Some(power);
            s.peak_power_w = s.peak_power_w.max(power.abs());
            for c in 0..self.n {
                s.peak_generalized_force_nm = s.peak_generalized_force_nm.max(r.loads[start + c].abs());
            }
            if let Some(k) = point_at {
                let f = Vector3::new(r.loads[k], r.loads[k + 1], r.loads[k + 2]);
                s.peak_force_n = s.peak_force_n.map(|p| p.max(f.norm()));
                if let Some(path) = &self.nominal[i] {
                    if let Some(x0) = path.get(self.record) {
                        let x = Vector3::new(r.loads[k + 3], r.loads[k + 4], r.loads[k + 5]);
                        let d = (x - x0).norm();
                        if d > s.max_deviation_m.unwrap_or(0.0) {
                            s.max_deviation_m = Some(d);
                            s.max_deviation_t_s = Some(r.t);
                        }
                    }
                }
            }
        }
        self.record += 1;
    }

    /// The totals so far.
    pub fn finish(&self) -> Vec<LoadSummary> {
        self.sums.clone()
    }
}
