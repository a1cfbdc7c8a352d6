//! Coordinates' motion types as OpenSim classifies them, and the units they decide (issue 29,
//! item 1): every OpenSim knee (a CustomJoint whose first axes are spline translations driven
//! by the knee angle) is rotational, so IK degrees are converted, `motion.mot` is written in
//! degrees, the `_deg` keys and displays hold metres for translations, and trajectory columns
//! carry the right unit.

use crate::common::*;
use sinew::io::problem::ProblemSource;
use sinew::model::MotionType;
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(rel)
}

fn opensim_types(model: &str) -> Vec<(String, MotionType)> {
    let text = std::fs::read_to_string(data("opensim_motion_types.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["models"][model]
        .as_array()
        .unwrap_or_else(|| panic!("no OpenSim answer for {model}"))
        .iter()
        // sinew's q holds the independent, unlocked coordinates, in OpenSim's order.
        .filter(|c| !c["dependent"].as_bool().unwrap() && !c["locked"].as_bool().unwrap())
        .map(|c| {
            let t = match c["motion_type"].as_str().unwrap() {
                "Rotational" => MotionType::Rotational,
                "Translational" => MotionType::Translational,
                "Coupled" => MotionType::Coupled,
                other => panic!("{other}"),
            };
            (c["name"].as_str().unwrap().to_string(), t)
        })
        .collect()
}

#[test]
fn motion_types_equal_opensims_on_its_models() {
    // gait10dof18musc and leg6dof9musc: knees are CustomJoints with spline translations
    // first; gait2392: every joint a CustomJoint; arm26: CustomJoints of one rotation.
    for model in [
        "gait10dof18musc/subject01.osim",
        "gait2392/subject01_simbody_adjusted.osim",
        "leg6dof9musc.osim",
        "arm26.osim",
    ] {
        let p = ProblemSource::read(&data(model)).unwrap().validate().unwrap_or_else(|e| panic!("{model}: {e}"));
        let expect = opensim_types(model);
        let got: Vec<(String, MotionType)> =
            p.model.tree.coordinate_names().into_iter().zip(p.model.tree.motion_types().iter().copied()).collect();
        assert_eq!(got, expect, "{model}");
    }
    // The bundled problem imported from leg6dof9musc: the knee is rotational, the pelvis
    // translations translational.
    let p = load("leg6dof9musc.json");
    let t = p.model.tree.motion_types();
    let names = p.model.tree.coordinate_names();
    let of = |n: &str| t[names.iter().position(|x| x == n).unwrap()];
    assert_eq!(of("knee_angle_r"), MotionType::Rotational);
    assert_eq!(of("pelvis_ty"), MotionType::Translational);
}

#[test]
fn the_synthetic_custom_joints_classify_as_opensim_did() {
    // OpenSim 4.6's answers for one-coordinate CustomJoints (rotation1 and/or translation1),
    // through sinew's import of the same joints.
    let text = std::fs::read_to_string(data("opensim_motion_types.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rules = v["synthetic_custom_joint_rules"].as_array().unwrap();
    assert_eq!(rules.len(), 12);
    let function = |kind: &str| -> String {
        if let Some(args) = kind.strip_prefix("Linear(") {
            let (a, b) = args.trim_end_matches(')').split_once(',').unwrap();
            format!("<LinearFunction><coefficients>{a} {b}</coefficients></LinearFunction>")
        } else if kind == "Constant" {
            "<Constant><value>0.2</value></Constant>".into()
        } else {
            "<SimmSpline><x>-1 0 1 2</x><y>0.1 0 0.1 0.4</y></SimmSpline>".into()
        }
    };
    for r in rules {
        let (rot, trans) = (r["rotation1_function"].as_str(), r["translation1_function"].as_str());
        let axis = |name: &str, f: Option<&str>, dir: &str| match f {
            Some(k) => format!(
                "<TransformAxis name=\"{name}\"><coordinates>c</coordinates><axis>{dir}</axis>{}</TransformAxis>",
                function(k)
            ),
            None => String::new(),
        };
        let xml = format!(
            r#"<?xml version="1.0"?><OpenSimDocument Version="40000"><Model name="m"><gravity>0 -9.81 0</gravity>
            <BodySet><objects><Body name="b"><mass>1</mass><mass_center>0 0 0</mass_center><inertia>1 1 1 0 0 0</inertia></Body></objects></BodySet>
            <JointSet><objects><CustomJoint name="j"><socket_parent_frame>ground</socket_parent_frame><socket_child_frame>b</socket_child_frame>
            <coordinates><Coordinate name="c"><default_value>0.1</default_value></Coordinate></coordinates>
            <SpatialTransform>{}{}</SpatialTransform></CustomJoint></objects></JointSet></Model></OpenSimDocument>"#,
            axis("rotation1", rot, "0 0 1"),
            axis("translation1", trans, "1 0 0"),
        );
        let imp = sinew::io::osim::import_str(&xml, Path::new("synthetic.osim"), &Default::default());
        let expect = r["motion_type"].as_str().unwrap();
        match imp {
            // A constant rotation alone leaves no coordinate: nothing to classify.
            Err(_) | Ok(_) if rot == Some("Constant") && trans.is_none() => continue,
            Ok(imp) => {
                let p = sinew::Problem::from_parsed(&imp.problem, Path::new("synthetic.osim")).unwrap();
                assert_eq!(p.model.tree.motion_types()[0].name(), expect, "rotation1 {rot:?}, translation1 {trans:?}");
            }
            Err(e) => panic!("rotation1 {rot:?}, translation1 {trans:?}: {e}"),
        }
    }
}

#[test]
fn a_walk_in_degrees_reads_its_knees_in_degrees_and_its_pelvis_in_metres() {
    let mot = data("gait10dof18musc/subject01_walk_IK.mot");
    let table = sinew::io::table::read_table(&mot).unwrap();
    let p = ProblemSource::read(&data("gait10dof18musc/subject01.osim"))
        .unwrap()
        .with_motion(&mot, None)
        .validate()
        .unwrap();
    let m = p.reference.motion().unwrap();
    let names = p.model.tree.coordinate_names();
    let col = |n: &str| table.columns[table.labels.iter().position(|l| l == n).unwrap()].clone();
    let k = 40;
    let _ = m;
    let sample = p.reference.sample(table.time[k]);
    for (j, n) in names.iter().enumerate() {
        let file = col(n)[k];
        let expect = if n == "pelvis_tx" || n == "pelvis_ty" { file } else { file.to_radians() };
        // The spline samples a uniform grid; the file's times are rounded to 8 decimals.
        assert!((sample.q[j] - expect).abs() < 1e-6, "{n}: {} vs the file's {file}", sample.q[j]);
    }
}

#[test]
fn motion_mot_writes_rotations_in_degrees_and_translations_in_metres() {
    let p = ProblemSource::read(&data("gait10dof18musc/subject01.osim")).unwrap().validate().unwrap();
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let mut rec = sinew::sim::StepRecord::zeros(n, m);
    let q: Vec<f64> = (0..n).map(|j| 0.1 + 0.05 * j as f64).collect();
    rec.q.copy_from_slice(&q);
    let dir = std::env::temp_dir().join(format!("sinew-motion-types-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut out = sinew::output::opensim::OpenSimResults::new(&p.model, &dir, "g10");
    use sinew::sim::Observer;
    out.start(&sinew::sim::RunInfo {
        problem: "g10".into(),
        resolver: sinew::ResolverKind::Qp,
        records: 2,
        joint_names: p.model.tree.coordinate_names(),
        joint_motion_types: p.model.tree.motion_types().to_vec(),
        muscle_names: p.model.muscles.iter().map(|m| m.name.clone()).collect(),
        dt_s: 0.01,
        load_columns: Vec::new(),
        actuator_names: Vec::new(),
        actuator_optimal_force: Vec::new(),
        actuator_columns: Vec::new(),
    });
    out.record(&rec).unwrap();
    rec.t = 0.01;
    out.record(&rec).unwrap();
    out.commit().unwrap();
    let t = sinew::io::table::read_table(&dir.join("motion.mot")).unwrap();
    assert_eq!(t.in_degrees(), Some(true));
    for (j, (name, ty)) in p.model.tree.coordinate_names().iter().zip(p.model.tree.motion_types()).enumerate() {
        let k = t.labels.iter().position(|l| l == name).unwrap();
        let expect = if *ty == MotionType::Translational { q[j] } else { q[j].to_degrees() };
        assert!((t.columns[k][0] - expect).abs() < 1e-9 * expect.abs().max(1.0), "{name}: {}", t.columns[k][0]);
    }
    let knee = t.labels.iter().position(|l| l == "knee_angle_r").unwrap();
    assert!(t.columns[knee][0] > 10.0, "the knee in degrees");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trajectory_columns_carry_each_coordinates_unit() {
    let p = load("leg6dof9musc.json");
    let names = p.model.tree.coordinate_names();
    let muscles: Vec<String> = p.model.muscles.iter().map(|m| m.name.clone()).collect();
    let h = sinew::output::trajectory::csv_header(&names, p.model.tree.motion_types(), &muscles);
    let cols: Vec<&str> = h.split(',').collect();
    for c in [
        "q_pelvis_tx_m",
        "qdot_pelvis_tx_m_s",
        "qref_pelvis_ty_m",
        "q_pelvis_ty_mm",
        "q_knee_angle_r_rad",
        "q_knee_angle_r_deg",
    ] {
        assert!(cols.contains(&c), "{c} in {h}");
    }
    for c in ["q_pelvis_tx_rad", "q_pelvis_tx_deg", "q_knee_angle_r_m"] {
        assert!(!cols.contains(&c), "{c} in {h}");
    }
}

#[test]
fn deg_keys_hold_metres_for_translations() {
    // gait10dof18musc's default pelvis height 0.95 m is the imported target, not 54.4 "deg".
    let src = ProblemSource::read(&data("gait10dof18musc/subject01.osim")).unwrap();
    let sinew::io::problem::ReferenceSpec::Step { target_deg } = &src.file.reference else { panic!("a step") };
    let p = src.validate().unwrap();
    let names = p.model.tree.coordinate_names();
    let ty = names.iter().position(|n| n == "pelvis_ty").unwrap();
    assert!((target_deg[ty] - 0.95).abs() < 0.01, "target_deg of pelvis_ty: {}", target_deg[ty]);
    assert!((p.reference.target()[ty] - target_deg[ty]).abs() < 1e-15, "read back in metres");
    assert!(p.model.posture_text(&p.reference.target(), 3).contains("0.95 m"));
    // A fixed initial posture and a minimum-jerk move in display units.
    let mut file = src.file.clone();
    let mut q_deg = vec![0.0; names.len()];
    q_deg[ty] = 0.9;
    q_deg[names.iter().position(|n| n == "knee_angle_r").unwrap()] = -30.0;
    file.initial_state = sinew::sim::InitialPosture::Fixed { q_deg: q_deg.clone() };
    let p = sinew::Problem::from_parsed(&file, &src.path).unwrap();
    let q0 = sinew::run::simulate::initial_posture(&p, 0).unwrap();
    assert!((q0[ty] - 0.9).abs() < 1e-15);
    assert!((q0[names.iter().position(|n| n == "knee_angle_r").unwrap()] + 30f64.to_radians()).abs() < 1e-15);
}

#[test]
fn the_start_spread_of_a_translation_is_in_metres() {
    // tree_prismatic's `lift` slides; spread_deg = 10 used to move it up to 0.17 m.
    let src =
        ProblemSource::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tree_prismatic.json")).unwrap();
    let mut file = src.file.clone();
    file.initial_state =
        serde_json::from_str(r#"{"type": "random_around_target", "spread_deg": 10, "spread_m": 0.004}"#).unwrap();
    let p = sinew::Problem::from_parsed(&file, &src.path).unwrap();
    let lift = p.model.tree.coordinate_names().iter().position(|n| n == "lift").unwrap();
    assert_eq!(p.model.tree.motion_types()[lift], MotionType::Translational);
    let target = p.reference.target();
    let (mut widest_lift, mut widest_angle) = (0.0f64, 0.0f64);
    for seed in 0..200 {
        let q = sinew::run::simulate::initial_posture(&p, seed).unwrap();
        for j in 0..q.len() {
            let d = (q[j] - target[j]).abs();
            if j == lift {
                widest_lift = widest_lift.max(d);
            } else {
                widest_angle = widest_angle.max(d);
            }
        }
    }
    assert!(widest_lift <= 0.004 && widest_lift > 0.003, "lift spread {widest_lift} m");
    assert!(widest_angle <= 10f64.to_radians() && widest_angle > 9f64.to_radians(), "angle spread {widest_angle} rad");
    // The default: 1 cm.
    file.initial_state = serde_json::from_str(r#"{"type": "random_around_target", "spread_deg": 10}"#).unwrap();
    let p = sinew::Problem::from_parsed(&file, &src.path).unwrap();
    let q = sinew::run::simulate::initial_posture(&p, 3).unwrap();
    assert!((q[lift] - target[lift]).abs() <= sinew::sim::initial::DEFAULT_SPREAD_M);
}

#[test]
fn tracking_errors_of_translations_are_in_metres() {
    // tree_prismatic from a posture off its target: the lift's error is reported in m.
    let src =
        ProblemSource::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tree_prismatic.json")).unwrap();
    let p = src.validate().unwrap();
    let lift = p.model.tree.coordinate_names().iter().position(|n| n == "lift").unwrap();
    let n = p.model.dof();
    let m = p.model.n_muscles();
    let mut rec = sinew::sim::StepRecord::zeros(n, m);
    rec.q_ref.copy_from_slice(&p.reference.target());
    rec.q.copy_from(&rec.q_ref);
    rec.q[lift] += 0.002;
    rec.q[lift + 1] += 0.5f64.to_radians();
    let zeros = sinew::math::DVec::zeros;
    let run = sinew::sim::Simulation {
        options: p.sim_options(),
        initial: sinew::sim::InitialState {
            q: rec.q.clone(),
            qd: zeros(n),
            phi: zeros(m),
            s: zeros(m),
            actuator_force: zeros(0),
        },
        trace: sinew::sim::Trace { steps: vec![rec.clone(), rec.clone()], ..Default::default() },
        stats: Default::default(),
        last: rec,
        wall_time_s: 0.0,
        recording_wall_time_s: 0.0,
    };
    let s = sinew::report::summarise(&p, &run);
    assert!((s.tracking.final_error_m.unwrap() - 0.002).abs() < 1e-12);
    assert!((s.tracking.rms_error_m.unwrap() - 0.002).abs() < 1e-12);
    assert!((s.tracking.final_error_deg - 0.5).abs() < 1e-9, "{}", s.tracking.final_error_deg);
    assert!((s.tracking.final_error_per_joint_deg[lift] - 0.002).abs() < 1e-12);
    assert_eq!(s.motion_types[lift], MotionType::Translational);
}

#[test]
fn a_walk_without_ground_reactions_needs_reserves_of_about_body_weight() {
    // gait10dof18musc's walk, 6 Hz, a reserve of 1000 on every coordinate, no ground
    // reactions: the pelvis's vertical reserve carries the body (m g plus the centre of
    // mass's vertical acceleration), the others far less. With the knees read as metres
    // every frame needed reserves up to 3e5 N·m.
    let mot = data("gait10dof18musc/subject01_walk_IK.mot");
    let p = ProblemSource::read(&data("gait10dof18musc/subject01.osim"))
        .unwrap()
        .with_motion(&mot, Some(6.0))
        .validate()
        .unwrap();
    let specs = sinew::io::actuators::reserve_specs(&p.model.tree.coordinate_names(), 1000.0, None).unwrap();
    let actuators = sinew::io::actuators::validate(&specs, &p.model.tree, &[], &p.path).unwrap();
    let so = sinew::static_opt::along::static_opt_along_until(
        &p.model,
        &actuators,
        &p.loads,
        p.reference.motion().unwrap(),
        &sinew::static_opt::along::MotionStaticOptSettings::default(),
        &|| false,
    )
    .unwrap();
    assert!(so.failures.is_empty(), "{} failed frames", so.failures.len());
    let weight_n = p.model.tree.total_mass() * 9.80665;
    let names = &so.coordinate_names;
    let ty = names.iter().position(|n| n == "pelvis_ty").unwrap();
    let peak = |j: usize| so.actuator_torque.iter().map(|r| r[j].abs()).fold(0.0, f64::max);
    let mean_ty = so.actuator_torque.iter().map(|r| r[ty]).sum::<f64>() / so.actuator_torque.len() as f64;
    assert!(
        (mean_ty / weight_n - 1.0).abs() < 0.1,
        "mean vertical reserve {mean_ty:.1} N, body weight {weight_n:.1} N"
    );
    for j in 0..names.len() {
        assert!(peak(j) < 1.5 * weight_n, "{}: peak reserve {:.1}", names[j], peak(j));
    }
}
