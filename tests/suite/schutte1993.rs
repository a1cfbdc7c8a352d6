//! The Schutte 1993 family (`sinew::model::curves::schutte1993`, OpenSim 4.6's
//! `Schutte1993Muscle_Deprecated`): its force–velocity relation against OpenSim's own velocity
//! formula (`calcFiberVelocity`, written out below from its published source), inverses,
//! slopes against central differences, and the wrist model of OpenSim's collection imported
//! with its 25 muscles' own curves.

use sinew::io::osim::{import_file, ImportOptions};
use sinew::model::curves::schutte1993::{Knots, ECCENTRIC_FORCE_MAX, KV, SLOPE_K};
use sinew::model::curves::{Schutte1993, Schutte1993Params};
use sinew::model::muscle::opensim::Family;
use sinew::model::CurveFamily;
use std::path::Path;

/// OpenSim's `Schutte1993Muscle_Deprecated::calcFiberVelocity`: the normalised fibre velocity
/// at activation `a`, active force–length factor `f_l`, velocity-dependent fibre force `f_vd`
/// and damping `d` (its three branches, each the root of a quadratic).
fn opensim_fiber_velocity(a: f64, f_l: f64, f_vd: f64, d: f64) -> f64 {
    if f_vd < -d {
        f_vd / d
    } else if f_vd < a * f_l {
        let c = KV * (f_vd - a * f_l) / d;
        let b = -KV * (f_vd / KV + a * f_l + d) / d;
        (-b - (b * b - 4.0 * c).sqrt()) / 2.0
    } else {
        let c = -(SLOPE_K * KV / (d * (KV + 1.0))) * (f_vd - a * f_l);
        let b = -(f_vd / d - ECCENTRIC_FORCE_MAX * a * f_l / d - SLOPE_K * KV / (KV + 1.0));
        (-b + (b * b - 4.0 * c).sqrt()) / 2.0
    }
}

fn default_curves() -> Schutte1993 {
    Schutte1993::new(&Schutte1993Params::default()).unwrap()
}

#[test]
fn the_damped_force_balance_is_opensims_fibre_velocity() {
    let s = default_curves();
    let d = s.fiber_damping();
    let mut worst: f64 = 0.0;
    for i in 0..40 {
        let a = 0.02 + 0.98 * i as f64 / 39.0;
        for j in 0..30 {
            let f_l = 0.2 + 0.8 * j as f64 / 29.0;
            for k in 0..60 {
                // Fibre forces from slack to beyond the eccentric plateau.
                let f_vd = 1.6 * a * f_l * k as f64 / 59.0;
                let v_opensim = opensim_fiber_velocity(a, f_l, f_vd, d);
                // sinew: the velocity at which a f_L f_V(ṽ) + d ṽ = f_vd.
                let v = s.velocity_at_activation(f_vd / f_l, a, f_l);
                worst = worst.max((v - v_opensim).abs() / v_opensim.abs().max(1e-3));
                // And back: the force balance at OpenSim's velocity is the fibre force.
                let back = a * f_l * s.force_velocity(v_opensim) + d * v_opensim;
                assert!((back - f_vd).abs() <= 1e-12 * (1.0 + f_vd), "a {a}, f_l {f_l}, f_vd {f_vd}: {back}");
            }
        }
    }
    assert!(worst <= 1e-10, "worst relative velocity difference {worst:e}");
}

#[test]
fn force_velocity_inverse_slope_and_end_points() {
    let s = default_curves();
    assert_eq!(s.force_velocity(-1.0), 0.0);
    assert_eq!(s.force_velocity(0.0), 1.0);
    assert!((s.force_velocity(-1e-12) - 1.0).abs() < 1e-10);
    assert!((s.force_velocity(1e9) - ECCENTRIC_FORCE_MAX).abs() < 1e-9);
    for k in 0..=400 {
        let v = -1.2 + 2.4 * k as f64 / 400.0;
        let (f, slope) = s.force_velocity_value_slope(v);
        if v > -1.0 && v.abs() > 1e-6 && (v + 1.0).abs() > 1e-6 {
            let h = 1e-7;
            let fd = (s.force_velocity(v + h) - s.force_velocity(v - h)) / (2.0 * h);
            assert!((slope - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "v {v}: slope {slope} vs {fd}");
            assert!((s.force_velocity_inverse(f) - v).abs() <= 1e-12 * (1.0 + v.abs()), "v {v}");
        }
        if k > 0 {
            assert!(f >= s.force_velocity(v - 2.4 / 400.0), "f_V decreases at {v}");
        }
    }
    assert_eq!(s.force_velocity_inverse(ECCENTRIC_FORCE_MAX), f64::INFINITY);
    assert_eq!(s.force_velocity_inverse(-0.5), -1.0);
}

#[test]
fn tendon_and_passive_curves_and_the_tendon_inverse() {
    let s = default_curves();
    assert_eq!(s.tendon_force(-0.01), 0.0);
    assert_eq!(s.tendon_force_slope(-0.01), 0.0);
    // The spline passes through its knots.
    let k = &Schutte1993Params::default().tendon_force_length_curve;
    for (x, y) in k.x.iter().zip(&k.y).filter(|(x, _)| **x >= 0.0) {
        assert!((s.tendon_force(*x) - y).abs() <= 1e-12 * (1.0 + y), "knot {x}");
    }
    for i in 1..=200 {
        let f = 2.0 * i as f64 / 200.0;
        let e = s.tendon_strain(f);
        assert!(e > 0.0 && (s.tendon_force(e) - f).abs() <= 1e-12 * (1.0 + f), "f {f}: ε {e}");
    }
    assert_eq!(s.tendon_strain(0.0), 0.0);
    // OpenSim's exponential passive curve when the muscle gives none: 1 at l̃ = 1.5.
    assert!((s.passive_force_length(1.5) - 1.0).abs() < 1e-15);
    let mut p = Schutte1993Params {
        passive_force_length_curve: Some(Knots { x: vec![0.0, 1.0, 2.0], y: vec![0.0, 0.0, 1.0] }),
        ..Schutte1993Params::default()
    };
    let with = Schutte1993::new(&p).unwrap();
    assert!(with.passive_force_length(1.0).abs() < 1e-15 && (with.passive_force_length(2.0) - 1.0).abs() < 1e-15);
    // The active curve is clamped at 0 (OpenSim's computeActuation).
    p.active_force_length_curve = Knots { x: vec![0.0, 0.5, 1.0, 1.5, 2.0], y: vec![-0.1, 0.0, 1.0, 0.0, -0.1] };
    let clamped = Schutte1993::new(&p).unwrap();
    assert_eq!(clamped.active_force_length(0.0), 0.0);
    assert!((clamped.active_force_length(1.0) - 1.0).abs() < 1e-15);
}

#[test]
fn bad_parameters_name_their_field() {
    let p = Schutte1993Params { time_scale: 0.0, ..Schutte1993Params::default() };
    assert_eq!(p.validate().unwrap_err().field, "time_scale");
    let mut p = Schutte1993Params::default();
    p.tendon_force_length_curve.x[3] = p.tendon_force_length_curve.x[2];
    let e = p.validate().unwrap_err();
    assert!(e.field == "tendon_force_length_curve" && e.reason.contains("strictly increasing"), "{e:?}");
}

#[test]
fn the_wrist_model_imports_with_each_muscles_own_curves() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/collection/wrist.osim");
    let imp = import_file(&path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let text = serde_json::to_string(&imp.problem).unwrap();
    let p = sinew::Problem::from_parsed(&imp.problem, &path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.model.n_muscles(), 25);
    let fcr = &p.model.muscles[p.model.muscle_index("FCR").unwrap()].hill;
    assert_eq!(fcr.family(), CurveFamily::Schutte1993);
    // FCR's own constants (the file) and V_max = L_opt / time_scale.
    assert_eq!((fcr.f_max, fcr.l_opt, fcr.l_slack), (59.7, 0.0628, 0.2185));
    assert!((fcr.v_max - 0.0628 / 0.1).abs() < 1e-15);
    // Its passive curve is the file's spline (1.17 at its knot l̃ = 1.65), not the default
    // exponential (e^{1.2} = 3.32 there).
    let h = fcr.l_opt * 0.05410521_f64.sin();
    let x = ((1.65 * fcr.l_opt).powi(2) - h * h).sqrt();
    assert!((fcr.parallel_force(x) / fcr.f_max - 1.17).abs() < 1e-12, "{}", fcr.parallel_force(x) / fcr.f_max);
    assert!(text.contains("\"schutte1993\""), "the problem file keeps the curves");
    // A muscle's curves round-trip through the problem file.
    let again: sinew::io::problem::schema::ProblemFile = serde_json::from_str(&text).unwrap();
    let q = sinew::Problem::from_parsed(&again, &path).unwrap();
    assert_eq!(q.model.muscles[3].hill, p.model.muscles[3].hill);
}

/// sinew's wrist muscles against OpenSim 4.6's own `Schutte1993Muscle_Deprecated` at 200
/// random muscle states (`tests/data/opensim/collection/wrist_schutte_reference.json`, written
/// by `tools/crosscheck/opensim_schutte.py`): at each state's fibre length and muscle length, the
/// tendon force, and the fibre velocity at which the fibre carries it at the state's
/// activation. OpenSim clamps the velocity-dependent fibre force at 0 where the passive fibre
/// pulls harder than the tendon (a slack tendon); the contract's force balance has no such
/// clamp, so those states are left out of the velocity (and counted).
#[test]
fn the_wrist_muscles_are_opensims_at_recorded_states() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/collection");
    let path = dir.join("wrist.osim");
    let imp = import_file(&path, &ImportOptions::default()).unwrap();
    let p = sinew::Problem::from_parsed(&imp.problem, &path).unwrap();
    let text = std::fs::read_to_string(dir.join("wrist_schutte_reference.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let records = reference["records"].as_array().unwrap();
    assert_eq!(records.len(), 200);
    let (mut compared, mut clamped, mut worst_force, mut worst_velocity) = (0, 0, 0.0_f64, 0.0_f64);
    for r in records {
        let get = |k: &str| r[k].as_f64().unwrap();
        let name = r["muscle"].as_str().unwrap();
        let h = &p.model.muscles[p.model.muscle_index(name).unwrap()].hill;
        let sinew::model::Curves::OpenSim(o) = &h.curves else { panic!("{name}") };
        let (a, l_m, length) = (get("activation"), get("fiber_length_m"), get("muscle_length_m"));
        // The fibre's projection on the line and the tendon, at constant fibre height.
        let height = h.l_opt * o.pennation_rad.sin();
        let x = (l_m * l_m - height * height).sqrt();
        let phi = h.force(length - x);
        let f_ref = get("tendon_force_n");
        worst_force = worst_force.max((phi - f_ref).abs() / f_ref.abs().max(1e-3 * h.f_max));
        let cos = x / l_m;
        if phi / cos < h.parallel_force(x) {
            clamped += 1;
            continue;
        }
        // u along the line; the fibre lengthens at v_M = −u cos α.
        let v = -h.rate_at_activation(phi, x, a) * cos;
        let v_ref = get("fiber_velocity_m_s");
        worst_velocity = worst_velocity.max((v - v_ref).abs() / v_ref.abs().max(1e-3 * h.v_max));
        compared += 1;
    }
    assert!(worst_force <= 1e-9, "tendon force: worst relative difference {worst_force:e}");
    assert!(worst_velocity <= 1e-9, "fibre velocity: worst relative difference {worst_velocity:e}");
    assert!(compared >= 150, "{compared} velocities compared, {clamped} states with OpenSim's clamp");
}
