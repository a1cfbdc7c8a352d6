//! `sinew inspect`: M(q), c(q, q̇), g(q), muscle lengths and moment arms at one state.

use crate::args::{load_problem, vector_arg, ActuatorArgs, LoadArgs};
use crate::report::Report;
use anyhow::Result;
use sinew::model::MotionType;
use std::fmt::Write as _;
use std::path::Path;

fn rows(m: &sinew::math::DMat) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

/// Parse `--point BODY:x,y,z` into the inspected point (an error names the argument).
fn point_arg(p: &sinew::Problem, q: &[f64], qd: &[f64], arg: &str) -> Result<sinew::run::inspect::PointInspection> {
    let bad = |why: String| anyhow::anyhow!("argument --point `{arg}`: {why} (expected BODY:x,y,z in m, body frame)");
    let (body, xyz) = arg.split_once(':').ok_or_else(|| bad("no `:` between the body and the point".into()))?;
    let v: Vec<f64> = xyz
        .split(',')
        .map(|s| s.trim().parse::<f64>().map_err(|_| bad(format!("`{s}` is not a number"))))
        .collect::<Result<_>>()?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad(format!("needs 3 finite coordinates, got {}", v.len())));
    }
    sinew::run::inspect::Inspection::point(p, q, qd, body, [v[0], v[1], v[2]]).ok_or_else(|| {
        let names: Vec<&str> = p.model.tree.bodies.iter().map(|b| b.name.as_str()).collect();
        bad(format!("unknown body `{body}` (bodies: {})", names.join(", ")))
    })
}

/// What `sinew inspect` was asked for.
pub struct InspectArgs<'a> {
    pub q: &'a [f64],
    pub qd: Option<&'a [f64]>,
    pub deg: bool,
    pub json: bool,
    pub points: &'a [String],
    /// The time of the loads (s, the run's clock).
    pub t: f64,
    pub loads: &'a LoadArgs,
    pub actuators: &'a ActuatorArgs,
}

pub fn run(problem: &Path, a: &InspectArgs) -> Result<Report> {
    let InspectArgs { q, qd, deg, json, points, t, loads, actuators } = *a;
    let p = load_problem(problem, loads, actuators)?;
    let n = p.model.dof();
    let types = p.model.tree.motion_types();
    let q = vector_arg("q", q, types, deg)?;
    let qd = match qd {
        Some(v) => vector_arg("qd", v, types, deg)?,
        None => vec![0.0; n],
    };
    let d = p.model.dynamics(&q, &qd);
    let k = p.model.muscle_kinematics(&q, &qd);
    if let Some(what) = sinew::run::inspect::first_non_finite(&p, &d, &k) {
        anyhow::bail!(
            "{}: the state q = {q:?}, q̇ = {qd:?} gives a result that is not finite: {what} (the values overflow; inspect a smaller state)",
            problem.display()
        );
    }
    let coordinates = p.model.tree.coordinate_names();
    let points = points.iter().map(|a| point_arg(&p, &q, &qd, a)).collect::<Result<Vec<_>>>()?;
    for pt in &points {
        let values = pt.position.iter().chain(&pt.velocity).chain(pt.jacobian.iter().flatten());
        if let Some(x) = values.copied().find(|x: &f64| !x.is_finite()) {
            anyhow::bail!(
                "point {}:{:?}: a value of its position, velocity or Jacobian is {x} (not finite)",
                pt.body,
                pt.point
            );
        }
    }
    let loads = sinew::run::inspect::LoadInspection::all(&p, &q, &qd, t);
    if json {
        let mut v = sinew::run::inspect::Inspection::at(&p, &q, &qd);
        v.points = points;
        v.loads = loads;
        return Ok(Report { stdout: serde_json::to_string_pretty(&v)? + "\n", warnings: p.notes.clone() });
    }
    let mut s = String::new();
    let speeds = if types.iter().all(|t| *t == MotionType::Rotational) { "rad/s" } else { "rad/s or m/s" };
    writeln!(s, "{} at q = {}, q̇ = {:?} {speeds}", p.name, p.model.posture_text(&q, 4), qd)?;
    writeln!(s, "joints: {}", coordinates.join(", "))?;
    writeln!(s, "mass matrix M(q) (kg·m²):")?;
    for r in rows(&d.mass_matrix) {
        writeln!(s, "  {}", r.iter().map(|x| format!("{x:12.6e}")).collect::<Vec<_>>().join(" "))?;
    }
    writeln!(s, "coriolis c(q, q̇) (N·m): {}", fmt_vec(d.coriolis.as_slice()))?;
    writeln!(s, "gravity  g(q)    (N·m): {}", fmt_vec(d.gravity.as_slice()))?;
    writeln!(s, "total mass: {:.5} kg", p.model.tree.total_mass())?;
    writeln!(s, "{:<18} {:>10}  moment arms (mm) per joint", "muscle", "length (m)")?;
    for (i, mu) in p.model.muscles.iter().enumerate() {
        let arms: Vec<String> = k.moment_arms.row(i).iter().map(|x| format!("{:8.2}", x * 1000.0)).collect();
        writeln!(s, "{:<18} {:>10.5}  {}", mu.name, k.length[i], arms.join(" "))?;
    }
    for l in &loads {
        writeln!(s, "load {} ({}) at t = {t} s: τ_ext (N·m or N) {}", l.name, l.kind, fmt_vec(&l.generalized_force))?;
    }
    for pt in &points {
        writeln!(s, "point {}:{:?} (body frame, m):", pt.body, pt.point)?;
        writeln!(s, "  position (m): {}", fmt_vec(&pt.position))?;
        writeln!(s, "  velocity (m/s): {}", fmt_vec(&pt.velocity))?;
        for (r, axis) in pt.jacobian.iter().zip(["x", "y", "z"]) {
            writeln!(s, "  ∂{axis}/∂q: {}", fmt_vec(r))?;
        }
    }
    Ok(Report { stdout: s, warnings: p.notes.clone() })
}

fn fmt_vec(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:12.6e}")).collect::<Vec<_>>().join(" ")
}
