//! One test per OpenSim element kind the importer converts (issue 31), each against OpenSim
//! 4.6's own numbers on a small model written for it: `tests/data/opensim/elements/*.osim` and
//! `reference.json`, both written by `tools/crosscheck/opensim_elements.py` (M, c, g in sinew's
//! coordinates, muscle lengths and moment arms, `CoordinateLimitForce` forces and each
//! actuator's generalized force per unit actuation, at random states).

use serde_json::Value;
use sinew::io::osim::{import_file, ImportOptions};
use sinew::model::LoadKind;
use sinew::Problem;
use std::path::{Path, PathBuf};

fn elements_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/elements")
}

fn reference(model: &str) -> Value {
    let text = std::fs::read_to_string(elements_dir().join("reference.json")).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    v["models"][model].clone()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn load(model: &str) -> Problem {
    let path = elements_dir().join(format!("{model}.osim"));
    let imp = import_file(&path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    Problem::from_parsed(&imp.problem, &path).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest |a − b| over two lists, relative to the largest |b| (at least `floor`).
fn rel_err(a: &[f64], b: &[f64], floor: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(floor, |m, x| m.max(x.abs()));
    a.iter().zip(b).fold(0.0_f64, |m, (x, y)| m.max((x - y).abs())) / scale
}

/// Every state of `model`'s reference: M, c, g to 1e-9 relative, muscle lengths and moment
/// arms to 1e-9 m; returns the problem and the reference for the kind-specific checks.
fn check_model(model: &str) -> (Problem, Value) {
    check_model_with(model, "c", 1e-9)
}

/// [`check_model`] with the Coriolis reference `c_key` (`c`: OpenSim's inverse dynamics;
/// `c_from_M`: the Christoffel symbols of OpenSim's M by central differences) to `c_tol`.
fn check_model_with(model: &str, c_key: &str, c_tol: f64) -> (Problem, Value) {
    let p = load(model);
    let r = reference(model);
    let names: Vec<String> = r["coordinates"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().into()).collect();
    assert_eq!(p.model.tree.coordinate_names(), names, "{model}: coordinates");
    let muscles: Vec<String> = r["muscles"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().into()).collect();
    assert_eq!(p.model.muscles.iter().map(|m| m.name.clone()).collect::<Vec<_>>(), muscles);
    for (k, s) in r["states"].as_array().unwrap().iter().enumerate() {
        let (q, qd) = (floats(&s["q"]), floats(&s["qd"]));
        let d = p.model.dynamics(&q, &qd);
        let m_ref: Vec<f64> = s["M"].as_array().unwrap().iter().flat_map(floats).collect();
        let n = q.len();
        let m: Vec<f64> = (0..n * n).map(|i| d.mass_matrix[(i / n, i % n)]).collect();
        assert!(rel_err(&m, &m_ref, 1e-12) < 1e-9, "{model} state {k}: M {m:?} vs {m_ref:?}");
        let (c_ref, g_ref) = (floats(&s[c_key]), floats(&s["g"]));
        assert!(
            rel_err(d.coriolis.as_slice(), &c_ref, 1e-12) < c_tol,
            "{model} state {k}: c {} vs {c_ref:?}",
            d.coriolis
        );
        assert!(rel_err(d.gravity.as_slice(), &g_ref, 1e-12) < 1e-9, "{model} state {k}: g {} vs {g_ref:?}", d.gravity);
        let kin = p.model.muscle_kinematics(&q, &qd);
        for (i, (l, arms)) in floats(&s["lengths"]).iter().zip(s["arms"].as_array().unwrap()).enumerate() {
            assert!(
                (kin.length[i] - l).abs() < 1e-9,
                "{model} state {k}: {} length {} vs {l}",
                muscles[i],
                kin.length[i]
            );
            for (j, a) in floats(arms).iter().enumerate() {
                let mine = kin.moment_arms[(i, j)];
                assert!((mine - a).abs() < 1e-9, "{model} state {k}: {} arm on {} {mine} vs {a}", muscles[i], names[j]);
            }
        }
    }
    (p, r)
}

#[test]
fn universal_joint_matches_opensim() {
    check_model("universal_joint");
}

#[test]
fn gimbal_joint_matches_opensim() {
    check_model("gimbal_joint");
}

#[test]
fn ball_joint_matches_opensim_in_euler_angle_rates() {
    // OpenSim's speeds are the angular velocity (q̇ = N u); the reference maps them to q̇.
    check_model("ball_joint");
}

#[test]
fn planar_joint_matches_opensim() {
    check_model("planar_joint");
}

#[test]
fn free_joint_matches_opensim_in_euler_angle_rates() {
    check_model("free_joint");
}

#[test]
fn three_rotations_of_one_coordinate_have_the_coriolis_term_of_opensim_s_mass_matrix() {
    // Rajagopal2016's walker knee turns about three axes as functions of the knee angle. There
    // OpenSim 4.6's inverse dynamics disagrees with the derivatives of its own M(q), the
    // Coriolis term the mass matrix determines (q̇ = u): sinew's c is that term.
    let (_, r) = check_model_with("three_rotations", "c_from_M", 1e-7);
    let off = r["states"]
        .as_array()
        .unwrap()
        .iter()
        .fold(0.0_f64, |m, s| m.max(rel_err(&floats(&s["c"]), &floats(&s["c_from_M"]), 1e-12)));
    assert!(off > 1e-2, "OpenSim's own c agrees with its M here ({off:e}): check c against it directly");
}

#[test]
fn multiplier_functions_and_their_chains_match_opensim() {
    check_model("multiplier_function");
}

#[test]
fn polynomial_functions_match_opensim_highest_power_first() {
    check_model("polynomial_function");
}

#[test]
fn natural_cubic_splines_match_opensim() {
    // OpenSim 4.6 reads `NaturalCubicSpline` as a `SimmSpline`.
    check_model("natural_cubic_spline");
}

#[test]
fn piecewise_linear_functions_match_opensim() {
    check_model("piecewise_linear_function");
}

#[test]
fn locked_and_constant_prescribed_coordinates_are_frozen_as_in_opensim() {
    let (p, _) = check_model("locked_prescribed");
    // knee locked at 0.4, slide prescribed at 0.07: neither is a coordinate.
    assert_eq!(p.model.tree.coordinate_names(), ["hip", "ankle"]);
}

#[test]
fn a_nonlinear_coupler_reduces_m_c_g_and_arms_as_opensim() {
    check_model("coordinate_coupler");
}

#[test]
fn coordinate_limit_forces_match_opensim_in_si_units() {
    let (p, r) = check_model("coordinate_limit_force");
    let n = p.model.dof();
    let mut scratch = sinew::model::loads::LoadScratch::new(n);
    let mut tau = vec![0.0; n];
    let mut checked = 0;
    for s in r["states"].as_array().unwrap() {
        let (q, qd) = (floats(&s["q"]), floats(&s["qd"]));
        let f = p.model.tree.frames(&q);
        for load in &p.loads.items {
            let LoadKind::CoordinateLimit(limit) = &load.kind else { panic!("{}", load.name) };
            assert!(load.known, "a passive force is known to the controller");
            load.generalized_force_into(&p.model.tree, &f, 0.0, &qd, &mut scratch, &mut tau);
            let want = s["limit_forces"][&load.name].as_f64().unwrap();
            let c = limit.coordinate;
            assert!((tau[c] - want).abs() <= 1e-9 * want.abs().max(1.0), "{}: {} vs OpenSim {want}", load.name, tau[c]);
            assert!(tau.iter().enumerate().all(|(j, x)| j == c || *x == 0.0));
            checked += usize::from(want != 0.0);
        }
    }
    assert!(checked >= 6, "the states should reach beyond the limits ({checked} non-zero forces)");
}

#[test]
fn coordinate_limit_force_rates_are_exact_on_dual_numbers() {
    let p = load("coordinate_limit_force");
    let n = p.model.dof();
    let loads = &p.loads;
    let mut w = sinew::model::LoadWorkspace::new(loads, n);
    // Inside the upper transition of the hip (30° + 0..10°) and past the slide's lower limit.
    let (q, qd, qdd) = ([0.6, -0.15], [0.7, -0.4], [1.3, 2.0]);
    let qq: Vec<sinew::math::Dual> = (0..n).map(|i| sinew::math::Dual::new(q[i], qd[i])).collect();
    let fd = p.model.tree.frames(&qq);
    loads.known_rate_into(&p.model.tree, &fd, 0.0, &qd, &qdd, &mut w);
    let h = 1e-6;
    let at = |s: f64, w: &mut sinew::model::LoadWorkspace| {
        let qs: Vec<f64> = (0..n).map(|i| q[i] + s * qd[i]).collect();
        let vs: Vec<f64> = (0..n).map(|i| qd[i] + s * qdd[i]).collect();
        loads.evaluate_into(&p.model.tree, &p.model.tree.frames(&qs), 0.0, &vs, w);
        w.known.clone()
    };
    let rate = w.known_rate.clone();
    let (plus, minus) = (at(h, &mut w), at(-h, &mut w));
    for i in 0..n {
        let fdiff = (plus[i] - minus[i]) / (2.0 * h);
        assert!((rate[i] - fdiff).abs() < 1e-5 * fdiff.abs().max(1.0), "coordinate {i}: {} vs {fdiff}", rate[i]);
    }
    assert!(rate.iter().all(|x| *x != 0.0), "{rate}");
}

fn check_actuators(kind: &str) {
    let (p, r) = check_model("actuators");
    let n = p.model.dof();
    let mut d = vec![0.0; n];
    let mut checked = 0;
    for s in r["states"].as_array().unwrap() {
        let q = floats(&s["q"]);
        let f = p.model.tree.frames(&q);
        for a in p.actuators.items.iter().filter(|a| a.kind.name() == kind) {
            a.direction_into(&p.model.tree, &f, &mut d);
            let want = floats(&s["actuators"][&a.name]);
            assert!(rel_err(&d, &want, 1e-12) < 1e-9, "{}: {d:?} vs OpenSim {want:?}", a.name);
            checked += 1;
        }
    }
    assert!(checked >= 6, "{kind}: {checked}");
}

#[test]
fn coordinate_actuators_match_opensim() {
    check_actuators("coordinate_actuator");
    let p = load("actuators");
    let a = p.actuators.items.iter().find(|a| a.name == "slide_act").unwrap();
    assert_eq!((a.optimal_force, a.min_control, a.max_control), (10.0, -1.0, 2.0));
    let a = p.actuators.items.iter().find(|a| a.name == "hip_act").unwrap();
    assert_eq!((a.min_control, a.max_control), (f64::NEG_INFINITY, f64::INFINITY), "-Inf, Inf: unbounded");
}

#[test]
fn point_actuators_match_opensim() {
    check_actuators("point_actuator");
}

#[test]
fn torque_actuators_match_opensim() {
    check_actuators("torque_actuator");
}
