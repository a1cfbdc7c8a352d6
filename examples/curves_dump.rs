//! Evaluate sinew's OpenSim curve families at given points and print JSON — the Rust side of
//! `tools/crosscheck/opensim_curves.py`.
//!
//! Reads from stdin a JSON array of jobs
//! `{"family": "thelen2003" | "degroote2016" | "millard2012" | "pennation", "params": {…},
//!   "eval": [{"curve": "<method>", "x": [...], "activation": [...]}]}`
//! (`params` are the family's parameter struct, partial allowed; `activation` only for the
//! Thelen `_at` methods; for `pennation`, `params` is `{"l_opt": …, "alpha_opt": …}` and the
//! curves are `cos_alpha` / `along_tendon` of the fibre length `x`; for `muscle`, `params` is
//! `{"model", "curves", "f_max", "l_opt", "l_slack", "v_max", "pennation_rad"}` and the curves
//! are the contract's `activation(x = Φ, y = x_line, z = u)`, `rate_at_activation(Φ, x_line,
//! activation)`, `cos_pennation(y)` and `tendon_length(Φ)`) and prints one array of
//! value arrays per job. Non-finite values print as `null`.
//!
//! `echo '[{"family":"degroote2016","params":{},"eval":[{"curve":"force_velocity","x":[0]}]}]' |
//!  cargo run --release --example curves_dump`

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use serde_json::Value;
use sinew::model::curves::{pennation, DeGroote2016, Millard2012, Millard2012Params, Thelen2003};
use sinew::model::{Curves, HillMuscle, OpenSimCurves, OpenSimFamily};
use std::io::Read;

#[derive(Deserialize)]
struct Job {
    family: String,
    #[serde(default)]
    params: Value,
    eval: Vec<Eval>,
}

#[derive(Deserialize)]
struct Eval {
    curve: String,
    x: Vec<f64>,
    #[serde(default)]
    activation: Vec<f64>,
    /// Second and third arguments of the `muscle` family's methods.
    #[serde(default)]
    y: Vec<f64>,
    #[serde(default)]
    z: Vec<f64>,
}

/// A whole muscle of an OpenSim family behind the contract.
#[derive(Deserialize)]
struct MuscleParams {
    model: String,
    #[serde(default)]
    curves: Value,
    f_max: f64,
    l_opt: f64,
    l_slack: f64,
    v_max: f64,
    pennation_rad: f64,
}

#[derive(Deserialize)]
struct PennationParams {
    l_opt: f64,
    alpha_opt: f64,
}

/// Parses the job's parameters (an absent/null block means the defaults).
fn params<T: serde::de::DeserializeOwned + Default>(v: &Value) -> Result<T> {
    if v.is_null() {
        Ok(T::default())
    } else {
        Ok(serde_json::from_value(v.clone())?)
    }
}

/// One curve of one family at one point.
macro_rules! family_curve {
    ($f:expr, $curve:expr, $x:expr, $a:expr) => {
        match $curve {
            "tendon_force" => $f.tendon_force($x),
            "tendon_force_slope" => $f.tendon_force_slope($x),
            "tendon_strain" => $f.tendon_strain($x),
            "active_force_length" => $f.active_force_length($x),
            "active_force_length_slope" => $f.active_force_length_slope($x),
            "passive_force_length" => $f.passive_force_length($x),
            "passive_force_length_slope" => $f.passive_force_length_slope($x),
            "force_velocity" => $f.force_velocity($x),
            "force_velocity_slope" => $f.force_velocity_slope($x),
            "force_velocity_inverse" => $f.force_velocity_inverse($x),
            "minimum_activation" => $f.minimum_activation(),
            "max_eccentric_multiplier" => $f.max_eccentric_multiplier(),
            other => $a(other)?,
        }
    };
}

/// A family with its parameters, parsed once per job.
enum Family {
    Thelen(Thelen2003),
    DeGroote(DeGroote2016),
    Millard(Box<Millard2012>),
    Pennation(PennationParams),
    Muscle(Box<HillMuscle>),
}

impl Family {
    fn parse(job: &Job) -> Result<Family> {
        Ok(match job.family.as_str() {
            "thelen2003" => Family::Thelen(params(&job.params)?),
            "degroote2016" => Family::DeGroote(params(&job.params)?),
            "millard2012" => {
                let p: Millard2012Params = params(&job.params)?;
                let m = Millard2012::new(&p).map_err(|e| anyhow::anyhow!("{} {}", e.field, e.reason))?;
                Family::Millard(Box::new(m))
            }
            "pennation" => Family::Pennation(serde_json::from_value(job.params.clone())?),
            "muscle" => {
                let p: MuscleParams = serde_json::from_value(job.params.clone())?;
                let family = match p.model.as_str() {
                    "thelen2003" => OpenSimFamily::Thelen2003(params(&p.curves)?),
                    "degroote2016" => OpenSimFamily::DeGroote2016(params(&p.curves)?),
                    "millard2012" => {
                        let mp: Millard2012Params = params(&p.curves)?;
                        let m = Millard2012::new(&mp).map_err(|e| anyhow::anyhow!("{} {}", e.field, e.reason))?;
                        OpenSimFamily::Millard2012(Box::new(m))
                    }
                    other => bail!("unknown muscle model {other}"),
                };
                Family::Muscle(Box::new(HillMuscle {
                    f_max: p.f_max,
                    l_opt: p.l_opt,
                    l_slack: p.l_slack,
                    v_max: p.v_max,
                    curves: Curves::OpenSim(OpenSimCurves { family, pennation_rad: p.pennation_rad }),
                }))
            }
            other => bail!("unknown family {other}"),
        })
    }

    /// `curve` at `x` (and activation `a` for Thelen's `_at` methods; `y`, `z` for muscles).
    fn eval(&self, curve: &str, x: f64, a: f64, y: f64, z: f64) -> Result<f64> {
        let unknown = |c: &str| -> Result<f64> { bail!("no curve {c} in this family") };
        Ok(match self {
            Family::Thelen(f) => {
                let thelen_at = |c: &str| -> Result<f64> {
                    Ok(match c {
                        "force_velocity_at" => f.force_velocity_at(x, a),
                        "force_velocity_slope_at" => f.force_velocity_slope_at(x, a),
                        "force_velocity_inverse_at" => f.force_velocity_inverse_at(x, a),
                        _ => unknown(c)?,
                    })
                };
                family_curve!(f, curve, x, thelen_at)
            }
            Family::DeGroote(f) => family_curve!(f, curve, x, unknown),
            Family::Millard(f) => family_curve!(f, curve, x, unknown),
            Family::Pennation(p) => {
                let pen = pennation(x, p.l_opt, p.alpha_opt);
                match curve {
                    "cos_alpha" => pen.cos_alpha,
                    "along_tendon" => pen.along_tendon,
                    c => unknown(c)?,
                }
            }
            // Contract methods: x = tendon force Φ (N), y = contractile length along the line
            // (m), z = shortening rate u (m/s), activation = a.
            Family::Muscle(m) => match curve {
                "activation" => m.activation(x, y, z),
                "rate_at_activation" => m.rate_at_activation(x, y, a),
                "cos_pennation" => m.cos_pennation(y),
                "tendon_length" => m.tendon_length(x),
                c => unknown(c)?,
            },
        })
    }
}

fn run(job: &Job) -> Result<Vec<Vec<f64>>> {
    let family = Family::parse(job)?;
    job.eval
        .iter()
        .map(|e| {
            e.x.iter()
                .enumerate()
                .map(|(i, &x)| {
                    let at = |v: &Vec<f64>, d: f64| v.get(i).copied().unwrap_or(d);
                    family.eval(&e.curve, x, at(&e.activation, 1.0), at(&e.y, 0.0), at(&e.z, 0.0))
                })
                .collect::<Result<Vec<f64>>>()
                .with_context(|| format!("curve {}", e.curve))
        })
        .collect()
}

fn main() -> Result<()> {
    let mut input = String::new();
    std::io::stdin().read_to_string(&mut input)?;
    let jobs: Vec<Job> = serde_json::from_str(&input).context("stdin: a JSON array of jobs")?;
    let mut results = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter().enumerate() {
        results.push(run(job).with_context(|| format!("job {i} ({})", job.family))?);
    }
    println!("{}", serde_json::to_string(&results)?);
    Ok(())
}
