//! Evaluate sinew's metabolic probes at given muscle states and print JSON — the Rust side of
//! `tools/crosscheck/opensim_metabolics.py` (a testing hook, not a user command).
//!
//! Reads from stdin one JSON object
//! `{"body_mass_kg": M, "muscles": [ProbeMuscle…], "states": [[MuscleState per muscle]…],
//!   "probes": [{"name", "settings": MetabolicModel, "parameters": [MuscleParameters per
//!   muscle] (optional: else each muscle's own)}…]}`
//! (the types of `sinew::model::metabolics`) and prints
//! `{"probes": {"<probe>": {"muscle_mass_kg": […], "rates": [[total, basal, muscle…] per
//! state]}}, "us_per_probe_evaluation": t}` (W; `t` the mean wall time of one probe at one
//! state, all its muscles, µs).
//!
//! `cargo run --release --example metabolics_dump < states.json`

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use sinew::model::metabolics::{MetabolicModel, MetabolicsProbe, MuscleParameters, MuscleState, ProbeMuscle};
use std::collections::BTreeMap;
use std::io::Read;
use std::time::Instant;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Input {
    body_mass_kg: f64,
    muscles: Vec<ProbeMuscle>,
    states: Vec<Vec<MuscleState>>,
    probes: Vec<ProbeInput>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProbeInput {
    name: String,
    settings: MetabolicModel,
    #[serde(default)]
    parameters: Option<Vec<MuscleParameters>>,
}

#[derive(Serialize)]
struct Output {
    probes: BTreeMap<String, ProbeOutput>,
    us_per_probe_evaluation: f64,
}

#[derive(Serialize)]
struct ProbeOutput {
    muscle_mass_kg: Vec<f64>,
    rates: Vec<Vec<f64>>,
}

fn main() -> Result<()> {
    let mut text = String::new();
    std::io::stdin().read_to_string(&mut text).context("reading stdin")?;
    let input: Input = serde_json::from_str(&text).context("parsing the input JSON")?;
    let mut out = BTreeMap::new();
    let (mut seconds, mut evaluations) = (0.0, 0usize);
    for p in &input.probes {
        let mut muscles = input.muscles.clone();
        if let Some(params) = &p.parameters {
            anyhow::ensure!(params.len() == muscles.len(), "probe {}: {} parameter sets", p.name, params.len());
            for (m, q) in muscles.iter_mut().zip(params) {
                m.parameters = *q;
            }
        }
        let probe = MetabolicsProbe::new(&p.settings, &muscles, input.body_mass_kg)
            .map_err(|e| anyhow::anyhow!("probe {}: {e}", p.name))?;
        let mut r = probe.rates();
        let mut rows = Vec::with_capacity(input.states.len());
        for (k, s) in input.states.iter().enumerate() {
            anyhow::ensure!(s.len() == muscles.len(), "state {k}: {} muscle states", s.len());
            let clock = Instant::now();
            probe.evaluate_into(s, &mut r);
            seconds += clock.elapsed().as_secs_f64();
            evaluations += 1;
            let mut row = vec![r.total_w, r.basal_w];
            row.extend(r.muscles.iter().map(|m| m.total_w));
            rows.push(row);
        }
        out.insert(p.name.clone(), ProbeOutput { muscle_mass_kg: probe.muscle_masses_kg(), rates: rows });
    }
    let us_per_probe_evaluation = 1e6 * seconds / evaluations.max(1) as f64;
    println!("{}", serde_json::to_string(&Output { probes: out, us_per_probe_evaluation })?);
    Ok(())
}
