//! The kinematic tree and joint kinds: a branched model's inertia decouples into its
//! branches, a sliding block has M = m and g = −m gravity·axis, fixed joints only place frames,
//! and a closed loop runs on a tree with a prismatic joint. (The same tree is cross-checked
//! against Pinocchio by tools/crosscheck in CI: tests/data/tree_prismatic.json.)

use serde_json::{json, Value};
use sinew::run::simulate::simulate;
use sinew::sim::SimOptions;
use sinew::Problem;
use std::path::Path;

fn problem(v: Value) -> Problem {
    Problem::from_json_str(&v.to_string(), Path::new("<test>")).unwrap_or_else(|e| panic!("{e}"))
}

fn inertia(a: f64) -> Value {
    json!({"ixx": a, "iyy": 0.3 * a, "izz": 1.1 * a, "ixy": 0.01 * a, "ixz": -0.02 * a, "iyz": 0.015 * a})
}

/// One arm: two revolutes hanging from `parent` (a body name or `ground`), as joint and body
/// lists.
fn arm(side: &str, parent: &str, at: [f64; 3], scale: f64) -> (Vec<Value>, Vec<Value>) {
    let joints = vec![
        json!({"name": format!("{side}_shoulder"), "parent": parent, "origin": at, "axis": [0.3, 0.1, 1.0]}),
        json!({"name": format!("{side}_elbow"), "origin": [0.0, -0.3 * scale, 0.02], "axis": [1.0, 0.2, 0.0]}),
    ];
    let bodies = vec![
        json!({"name": format!("{side}_upper"), "joint": format!("{side}_shoulder"), "mass": 2.0 * scale,
               "com": [0.01, -0.15 * scale, 0.0], "inertia": inertia(0.02 * scale)}),
        json!({"name": format!("{side}_fore"), "joint": format!("{side}_elbow"), "mass": 1.3 * scale,
               "com": [0.0, -0.12 * scale, 0.01], "inertia": inertia(0.01 * scale)}),
    ];
    (joints, bodies)
}

fn muscle(name: &str, from: (&str, [f64; 3]), to: (&str, [f64; 3])) -> Value {
    json!({"name": name, "f_max": 500.0, "l_opt": 0.1, "l_slack": 0.1,
           "path": [{"body": from.0, "point": from.1}, {"body": to.0, "point": to.1}]})
}

fn model(joints: Vec<Value>, bodies: Vec<Value>, muscles: Vec<Value>, n: usize) -> Value {
    json!({"name": "t", "gravity": [0.0, -9.81, 0.0], "joints": joints, "bodies": bodies, "muscles": muscles,
           "reference": {"type": "step", "target_deg": vec![10.0; n]}})
}

#[test]
fn a_branched_model_has_a_block_diagonal_mass_matrix_equal_to_its_chains() {
    // A trunk fixed to ground (a fixed joint), two arms hanging from it.
    let trunk_joint = json!({"name": "base", "kind": "fixed", "origin": [0.0, 1.2, 0.0]});
    let trunk =
        json!({"name": "trunk", "joint": "base", "mass": 30.0, "com": [0.0, 0.2, 0.0], "inertia": inertia(0.5)});
    let (lj, lb) = arm("l", "trunk", [0.0, 0.4, -0.2], 1.0);
    let (rj, rb) = arm("r", "trunk", [0.01, 0.42, 0.2], 1.1);
    let m_l = muscle("l_m", ("trunk", [0.0, 0.5, -0.25]), ("l_upper", [0.02, -0.1, 0.0]));
    let m_r = muscle("r_m", ("trunk", [0.0, 0.5, 0.25]), ("r_upper", [0.02, -0.1, 0.0]));
    let mut joints = vec![trunk_joint.clone()];
    joints.extend(lj.clone());
    joints.extend(rj.clone());
    let mut bodies = vec![trunk.clone()];
    bodies.extend(lb.clone());
    bodies.extend(rb.clone());
    let both = problem(model(joints, bodies, vec![m_l.clone(), m_r.clone()], 4));
    // Each arm alone on the same trunk.
    let alone = |j: Vec<Value>, b: Vec<Value>, m: Value| {
        let mut joints = vec![trunk_joint.clone()];
        joints.extend(j);
        let mut bodies = vec![trunk.clone()];
        bodies.extend(b);
        problem(model(joints, bodies, vec![m], 2))
    };
    let left = alone(lj, lb, m_l);
    let right = alone(rj, rb, m_r);
    assert_eq!(both.model.dof(), 4);
    assert_eq!(both.model.tree.coordinate_names(), ["l_shoulder", "l_elbow", "r_shoulder", "r_elbow"]);
    for k in 0..20 {
        let q: Vec<f64> = (0..4).map(|i| ((k * 7 + i * 3) as f64 * 0.37).sin() * 1.4).collect();
        let qd: Vec<f64> = (0..4).map(|i| ((k * 5 + i) as f64 * 0.53).cos() * 2.0).collect();
        let d = both.model.dynamics(&q, &qd);
        let dl = left.model.dynamics(&q[..2], &qd[..2]);
        let dr = right.model.dynamics(&q[2..], &qd[2..]);
        let scale = d.mass_matrix.amax();
        for i in 0..4 {
            for j in 0..4 {
                let expect = match (i < 2, j < 2) {
                    (true, true) => dl.mass_matrix[(i, j)],
                    (false, false) => dr.mass_matrix[(i - 2, j - 2)],
                    _ => 0.0,
                };
                assert!((d.mass_matrix[(i, j)] - expect).abs() <= 1e-14 * scale, "M[{i},{j}]");
            }
        }
        for i in 0..2 {
            assert!((d.gravity[i] - dl.gravity[i]).abs() < 1e-12 && (d.gravity[i + 2] - dr.gravity[i]).abs() < 1e-12);
            assert!(
                (d.coriolis[i] - dl.coriolis[i]).abs() < 1e-12 && (d.coriolis[i + 2] - dr.coriolis[i]).abs() < 1e-12
            );
        }
        // Moment arms: each muscle acts only on its own arm.
        let r = both.model.moment_arms(&q);
        assert_eq!((r[(0, 2)], r[(0, 3)], r[(1, 0)], r[(1, 1)]), (0.0, 0.0, 0.0, 0.0));
        assert!((r[(0, 0)] - left.model.moment_arms(&q[..2])[(0, 0)]).abs() < 1e-15);
    }
}

#[test]
fn a_block_on_a_prismatic_joint_has_m_equal_to_its_mass_and_g_equal_to_its_weight() {
    let m = 3.7;
    for axis in [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.3, -0.8, 0.5]] {
        let p = problem(json!({
            "name": "block", "gravity": [0.0, -9.81, 0.0],
            "joints": [{"name": "slide", "kind": "prismatic", "origin": [0.1, 0.2, 0.3], "axis": axis}],
            "bodies": [{"name": "block", "joint": "slide", "mass": m, "com": [0.05, 0.0, 0.0], "inertia": inertia(0.01)}],
            "muscles": [muscle("pull", ("ground", [0.1, 2.0, 0.3]), ("block", [0.0, 0.0, 0.0]))],
            "reference": {"type": "step", "target_deg": [0.0]}
        }));
        let a = nalgebra::Vector3::from(axis).normalize();
        let g_axis = nalgebra::Vector3::new(0.0, -9.81, 0.0).dot(&a);
        for q in [-0.4, 0.0, 0.9] {
            let d = p.model.dynamics(&[q], &[1.3]);
            assert!((d.mass_matrix[(0, 0)] - m).abs() < 1e-14, "M = {}", d.mass_matrix[(0, 0)]);
            assert!((d.gravity[0] + m * g_axis).abs() < 1e-13, "g = {} vs {}", d.gravity[0], -m * g_axis);
            assert!(d.coriolis[0].abs() < 1e-14, "a sliding block has no velocity-product force");
            // The muscle's moment arm is the unit pull direction projected on the axis.
            let lengths = p.model.muscle_lengths(&[q]);
            let h = 1e-6;
            let fd = -(p.model.muscle_lengths(&[q + h])[0] - p.model.muscle_lengths(&[q - h])[0]) / (2.0 * h);
            assert!((p.model.moment_arms(&[q])[(0, 0)] - fd).abs() < 1e-8, "R = −∂L/∂q");
            assert!(lengths[0] > 0.0);
        }
    }
}

#[test]
fn a_fixed_joint_only_places_its_frame() {
    // A body hanging from a fixed joint under a revolute equals the same body placed directly
    // on the revolute's frame with the fixed joint's offset.
    let via_fixed = problem(json!({
        "name": "f", "gravity": [0.0, -9.81, 0.0],
        "joints": [{"name": "hinge", "origin": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0]},
                   {"name": "weld", "kind": "fixed", "origin": [0.2, -0.1, 0.0]}],
        "bodies": [{"name": "link", "joint": "weld", "mass": 2.0, "com": [0.1, 0.0, 0.0], "inertia": inertia(0.02)}],
        "muscles": [muscle("m", ("ground", [0.0, 0.3, 0.0]), ("link", [0.1, 0.0, 0.0]))],
        "reference": {"type": "step", "target_deg": [10.0]}
    }));
    let direct = problem(json!({
        "name": "d", "gravity": [0.0, -9.81, 0.0],
        "joints": [{"name": "hinge", "origin": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0]}],
        "bodies": [{"name": "link", "joint": "hinge", "origin": [0.2, -0.1, 0.0], "mass": 2.0, "com": [0.1, 0.0, 0.0], "inertia": inertia(0.02)}],
        "muscles": [muscle("m", ("ground", [0.0, 0.3, 0.0]), ("link", [0.1, 0.0, 0.0]))],
        "reference": {"type": "step", "target_deg": [10.0]}
    }));
    assert_eq!(via_fixed.model.dof(), 1);
    for q in [-1.0, 0.3, 2.0] {
        let (a, b) = (via_fixed.model.dynamics(&[q], &[0.7]), direct.model.dynamics(&[q], &[0.7]));
        assert!((a.mass_matrix[(0, 0)] - b.mass_matrix[(0, 0)]).abs() < 1e-15);
        assert!((a.gravity[0] - b.gravity[0]).abs() < 1e-14 && (a.coriolis[0] - b.coriolis[0]).abs() < 1e-14);
        assert!((via_fixed.model.muscle_lengths(&[q])[0] - direct.model.muscle_lengths(&[q])[0]).abs() < 1e-15);
    }
}

#[test]
fn the_closed_loop_tracks_on_a_tree_with_a_prismatic_joint() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tree_prismatic.json");
    let src = sinew::io::problem::ProblemSource::read(&path).unwrap();
    // Lift the trunk by 2 cm while both arms move by 5° (in the horizontal plane: gravity off,
    // since the test model's muscles are not sized to hold it against gravity). The `_deg`
    // key holds the lift in metres (a translational coordinate, as in OpenSim's files).
    let mut file = src.file.clone();
    file.gravity = [0.0, 0.0, 0.0];
    file.reference =
        serde_json::from_value(json!({"type": "step", "target_deg": [0.02, 25.0, 35.0, 20.0, 30.0]})).unwrap();
    file.resolver.kind = sinew::ResolverKind::Qp;
    let p = Problem::from_parsed(&file, &path).unwrap();
    let run = simulate(&p, &SimOptions { t_end_s: 4.0, ..p.sim_options() }).unwrap();
    let s = sinew::report::summarise(&p, &run);
    assert_eq!(s.resolver_stats.saturated, 0, "no saturated evaluation");
    assert!(s.tracking.final_error_deg < 0.1, "final error {}°", s.tracking.final_error_deg);
    assert!(s.lyapunov.v_end < 1e-3 * s.lyapunov.v0);
    assert_eq!(s.violations.steps_activation_above_max, 0);
}
