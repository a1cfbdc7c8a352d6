//! Ground reactions in (issue 33): OpenSim's ExternalLoads files as `external_force` loads,
//! `sinew inverse-dynamics` against OpenSim 4.6's InverseDynamicsTool on gait10dof18musc's walk
//! (the tool's own output, `tests/data/opensim/oracle/g10_*.sto`), the generalized force of an
//! external force against the virtual work of its force and torque, its rate on dual numbers
//! against central differences in time, static optimisation that balances the loads (issue
//! 29 item 5), and named errors for bad load files.

use crate::common::*;
use serde_json::json;
use sinew::io::problem::{with_window, ProblemSource};
use sinew::io::table::read_table;
use sinew::math::Dual;
use sinew::model::loads::LoadWorkspace;
use sinew::{Problem, SinewError};
use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(name)
}

fn g10(name: &str) -> PathBuf {
    data(&format!("gait10dof18musc/{name}"))
}

fn sinew(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-grf-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// gait10dof18musc along its walk (0.5–1.9 s, 6 Hz), with the ExternalLoads `xml` if given.
fn walk(xml: Option<&Path>) -> sinew::Result<Problem> {
    let s = ProblemSource::read(&g10("subject01.osim"))?.with_motion(&g10("subject01_walk_IK.mot"), Some(6.0));
    let s = ProblemSource { file: with_window(&s.file, Some(0.5), Some(1.9)).unwrap(), path: s.path };
    s.with_external_loads(xml, None).validate()
}

fn err_text(r: sinew::Result<Problem>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// Against OpenSim.

#[test]
fn inverse_dynamics_of_the_walk_is_opensims_with_and_without_ground_reactions() {
    for (xml, oracle) in [(None, "oracle/g10_noloads.sto"), (Some(g10("subject01_walk_grf.xml")), "oracle/g10_grf.sto")]
    {
        let p = walk(xml.as_deref()).unwrap();
        let id = sinew::run::inverse_dynamics::inverse_dynamics(&p).unwrap();
        let cols = sinew::report::inverse_dynamics::columns(&p.model);
        let os = read_table(&data(oracle)).unwrap();
        // OpenSim's frames (85 on the resampled grid from 0.4999993 s) and its columns, in its
        // multibody-tree order.
        assert_eq!(cols.iter().map(|(_, l)| l.clone()).collect::<Vec<_>>(), os.labels, "{oracle}: columns");
        assert_eq!(id.time.len(), os.time.len());
        for (a, b) in id.time.iter().zip(&os.time) {
            assert!((a - b).abs() < 1e-9, "{oracle}: frame {a} vs {b}");
        }
        // The tool prints 8 decimals: agreement to its print.
        for (k, (c, label)) in cols.iter().enumerate() {
            let worst = (0..id.time.len())
                .map(|f| (id.generalized_force[f][*c] - os.columns[k][f]).abs())
                .fold(0.0_f64, f64::max);
            assert!(worst < 2e-8, "{oracle} {label}: {worst} off OpenSim");
        }
    }
}

#[test]
fn the_summary_names_the_pelvis_residuals_and_a_pinned_root_has_none() {
    let p = walk(Some(&g10("subject01_walk_grf.xml"))).unwrap();
    let id = sinew::run::inverse_dynamics::inverse_dynamics(&p).unwrap();
    let s = sinew::report::inverse_dynamics::InverseDynamicsSummary::of(&p, p.reference.motion().unwrap(), &id);
    let base = s.floating_base.expect("the pelvis floats");
    assert_eq!(base.body, "pelvis");
    let names: Vec<&str> = base.residuals.iter().map(|r| r.column.as_str()).collect();
    assert_eq!(names, ["pelvis_tilt_moment", "pelvis_tx_force", "pelvis_ty_force"]);
    // OpenSim's residuals with the ground reactions: peak / RMS 28.3 / 11.7 N·m, 44.9 / 14.0 N,
    // 55.6 / 19.9 N (without them ty carries the body weight, 880 / 728 N).
    for (r, (peak, rms)) in base.residuals.iter().zip([(28.286, 11.742), (44.893, 13.953), (55.634, 19.910)]) {
        assert!((r.peak_abs - peak).abs() < 1e-3 && (r.rms - rms).abs() < 1e-3, "{r:?}");
    }
    let arm = ProblemSource::read(&data("arm26.osim"))
        .unwrap()
        .with_motion(&data("arm26_InverseKinematics.mot"), Some(6.0))
        .validate()
        .unwrap();
    let id = sinew::run::inverse_dynamics::inverse_dynamics(&arm).unwrap();
    let s = sinew::report::inverse_dynamics::InverseDynamicsSummary::of(&arm, arm.reference.motion().unwrap(), &id);
    assert!(s.floating_base.is_none(), "arm26's shoulder is pinned to ground");
}

// ---------------------------------------------------------------------------------------------
// Physics.

#[test]
fn an_external_forces_generalized_force_is_the_virtual_work_of_its_force_and_torque() {
    // A constant force and torque given in the tibia's frame at a point given in the femur's,
    // applied to the foot: τ_c = F · ∂x/∂q_c + T · ω_c with F, T turned into ground, x the
    // foot's material point under the point and ω_c = ∂θ/∂q_c of the foot, both differenced
    // numerically from the frames.
    let dir = tmp_dir("virtual-work");
    let (f_local, p_local, t_local) = ([30.0, -700.0, 12.0], [0.05, -0.3, 0.02], [1.5, -4.0, 9.0]);
    let mut csv = String::from("time,F_x,F_y,F_z,P_x,P_y,P_z,M_x,M_y,M_z\n");
    for t in 0..4 {
        let row: Vec<String> = [f_local, p_local, t_local].iter().flatten().map(|x| x.to_string()).collect();
        csv += &format!("{t},{}\n", row.join(","));
    }
    std::fs::write(dir.join("loads.csv"), csv).unwrap();
    let mut file = ProblemSource::read(&g10("subject01.osim")).unwrap().file;
    file.loads =
        serde_json::from_value(json!([{"kind": "external_force", "name": "push", "applied_to_body": "calcn_r",
        "force_expressed_in_body": "tibia_r", "point_expressed_in_body": "femur_r", "force_identifier": "F_",
        "point_identifier": "P_", "torque_identifier": "M_", "data_file": "loads.csv"}]))
        .unwrap();
    let p = Problem::from_parsed(&file, &dir.join("problem.json")).unwrap();
    let tree = &p.model.tree;
    let n = tree.dof();
    let body = |name: &str| &tree.bodies[tree.bodies.iter().position(|b| b.name == name).unwrap()];
    // World rotation and origin of a body's frame.
    let pose = |q: &[f64], name: &str| {
        let f = tree.frames(q);
        let b = body(name);
        let r = f.rot[b.joint] * b.rotation.unwrap_or_else(nalgebra::Matrix3::identity);
        (r, f.origin[b.joint] + f.rot[b.joint] * b.origin)
    };
    let mut rng = sinew::math::SplitMix64::new(11);
    for _ in 0..5 {
        let q = random_vectors(&mut rng, n, 0.4);
        let qd = vec![0.0; n];
        let mut w = LoadWorkspace::new(&p.loads, n);
        p.loads.evaluate_into(tree, &tree.frames(&q), 1.5, &qd, &mut w);
        let (rt, _) = pose(&q, "tibia_r");
        let (rf, of) = pose(&q, "femur_r");
        let (rc, oc) = pose(&q, "calcn_r");
        let force = rt * nalgebra::Vector3::from(f_local);
        let torque = rt * nalgebra::Vector3::from(t_local);
        let x = of + rf * nalgebra::Vector3::from(p_local);
        let material = rc.transpose() * (x - oc);
        let h = 1e-6;
        for c in 0..n {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[c] += h;
            qm[c] -= h;
            let ((rp, op), (rm, om)) = (pose(&qp, "calcn_r"), pose(&qm, "calcn_r"));
            let dx = ((op + rp * material) - (om + rm * material)) / (2.0 * h);
            let d = (rp - rm) / (2.0 * h) * rc.transpose();
            let omega = nalgebra::Vector3::new(d[(2, 1)], d[(0, 2)], d[(1, 0)]);
            let expected = force.dot(&dx) + torque.dot(&omega);
            let got = w.samples[0].tau[c];
            assert!((got - expected).abs() < 1e-6 * (1.0 + expected.abs()), "coordinate {c}: {got} vs {expected}");
        }
        let pf = w.samples[0].point.unwrap();
        assert!((pf.force - force).norm() < 1e-9 && (pf.position - x).norm() < 1e-12);
    }
}

#[test]
fn the_ground_reactions_rate_on_dual_numbers_is_their_time_derivative() {
    let p = walk(Some(&g10("subject01_walk_grf.xml"))).unwrap();
    let tree = &p.model.tree;
    let n = tree.dof();
    let m = p.reference.motion().unwrap();
    let at = |t: f64| {
        let mut s = sinew::control::ReferenceSample {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            qddd: vec![0.0; n],
        };
        m.sample_into(t, &mut s);
        let mut w = LoadWorkspace::new(&p.loads, n);
        p.loads.evaluate_into(tree, &tree.frames(&s.q), t, &s.qd, &mut w);
        (s, w)
    };
    for t in [0.21, 0.63, 1.07] {
        let (s, mut w) = at(t);
        let dual: Vec<Dual> = s.q.iter().zip(&s.qd).map(|(q, v)| Dual::new(*q, *v)).collect();
        p.loads.known_rate_into(tree, &tree.frames(&dual), t, &s.qd, &s.qdd, &mut w);
        let h = 1e-6;
        let (lo, hi) = (at(t - h).1, at(t + h).1);
        for c in 0..n {
            let fd = (hi.known[c] - lo.known[c]) / (2.0 * h);
            let scale = 1.0 + fd.abs();
            assert!((w.known_rate[c] - fd).abs() < 1e-4 * scale, "t {t} coordinate {c}: {} vs {fd}", w.known_rate[c]);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Static optimisation and inverse dynamics balance the loads.

#[test]
fn static_optimisation_balances_the_inverse_dynamics_torque_less_the_loads() {
    // Issue 29 item 5: a problem's loads entered nothing (the .sto files were identical with and
    // without a joint_torque). Now the muscles produce τ_ID − τ_load.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("arm26.json")).unwrap()).unwrap();
    let bare = Problem::from_json_str(&v.to_string(), &problem_path("arm26.json")).unwrap();
    v["loads"] = json!([{"kind": "joint_torque", "name": "drive", "torque_nm": {"r_elbow_flex": 2.0}}]);
    let loaded = Problem::from_json_str(&v.to_string(), &problem_path("arm26.json")).unwrap();
    let motion = data("arm26_InverseKinematics.mot");
    let on = |p: &Problem| {
        let file = sinew::io::problem::with_motion(&ProblemSource::read(&p.path).unwrap().file, &motion, Some(6.0));
        let mut file = file;
        file.loads = serde_json::from_value(v["loads"].clone()).unwrap();
        if p.loads.is_empty() {
            file.loads.clear();
        }
        Problem::from_parsed(&file, &p.path).unwrap()
    };
    let (bare, loaded) = (on(&bare), on(&loaded));
    let settings = sinew::static_opt::along::MotionStaticOptSettings::default();
    let a = sinew::static_optimization(&bare, &settings).unwrap();
    let b = sinew::static_optimization(&loaded, &settings).unwrap();
    assert!(a.failures.is_empty() && b.failures.is_empty());
    let elbow = 1;
    for k in 0..a.time.len() {
        assert!((a.torque[k][elbow] - 2.0 - b.torque[k][elbow]).abs() < 1e-12, "frame {k}");
        assert_eq!(a.torque[k][0], b.torque[k][0]);
    }
    let differs =
        a.activation.iter().zip(&b.activation).any(|(x, y)| x.iter().zip(y).any(|(p, q)| (p - q).abs() > 1e-3));
    assert!(differs, "a 2 N·m elbow drive must change the muscles' share");
    // Inverse dynamics subtracts the drive too.
    let ia = sinew::run::inverse_dynamics::inverse_dynamics(&bare).unwrap();
    let ib = sinew::run::inverse_dynamics::inverse_dynamics(&loaded).unwrap();
    for k in 0..ia.time.len() {
        assert!((ia.generalized_force[k][elbow] - 2.0 - ib.generalized_force[k][elbow]).abs() < 1e-12);
        assert!((ia.generalized_force[k][elbow] - a.torque[k][elbow]).abs() < 1e-9, "the same q, q̇, q̈");
    }
}

// ---------------------------------------------------------------------------------------------
// Files and errors.

/// `subject01_walk_grf.xml` with `edit` applied, written (with its data file) into a fresh
/// folder.
fn edited_xml(tag: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let dir = tmp_dir(tag);
    let xml = std::fs::read_to_string(g10("subject01_walk_grf.xml")).unwrap();
    std::fs::copy(g10("subject01_walk_grf.mot"), dir.join("subject01_walk_grf.mot")).unwrap();
    let path = dir.join("grf.xml");
    std::fs::write(&path, edit(xml)).unwrap();
    path
}

#[test]
fn bad_load_files_are_errors_naming_the_element_and_the_column() {
    let element = "ExternalLoads[WalkingGRF]/objects/ExternalForce[right]";
    // An identifier that matches no column, and one that matches six.
    for (bad, count) in [("ground_force_q", "found 0"), ("ground_force", "found 6")] {
        let x = edited_xml("prefix", |s| {
            s.replacen("<force_identifier>ground_force_v<", &format!("<force_identifier>{bad}<"), 1)
        });
        let e = err_text(walk(Some(&x)));
        assert!(e.contains("grf.xml") && e.contains(&format!("{element}/force_identifier")), "{e}");
        assert!(e.contains(&format!("`{bad}`")) && e.contains(count) && e.contains("subject01_walk_grf.mot"), "{e}");
    }
    // An unknown body and an unknown frame.
    let x = edited_xml("body", |s| s.replacen("<applied_to_body>calcn_r<", "<applied_to_body>heel_r<", 1));
    let e = err_text(walk(Some(&x)));
    assert!(e.contains(&format!("{element}/applied_to_body")) && e.contains("heel_r") && e.contains("calcn_r"), "{e}");
    let x =
        edited_xml("frame", |s| s.replacen("<point_expressed_in_body>ground<", "<point_expressed_in_body>floor<", 1));
    let e = err_text(walk(Some(&x)));
    assert!(e.contains(&format!("{element}/point_expressed_in_body")) && e.contains("`floor`"), "{e}");
    // No data file anywhere.
    let x = edited_xml("nodata", |s| s.replace("subject01_walk_grf.mot", "missing.mot"));
    let e = err_text(walk(Some(&x)));
    assert!(e.contains("datafile") && e.contains("missing.mot"), "{e}");
    // Both parts off.
    let x = edited_xml("off", |s| {
        s.replacen("<force_identifier>ground_force_v<", "<force_identifier>Unassigned<", 1)
            .replacen("<point_identifier>ground_force_p<", "<point_identifier><", 1)
            .replacen("<torque_identifier>ground_torque_<", "<torque_identifier> <", 1)
    });
    let e = err_text(walk(Some(&x)));
    assert!(e.contains(&format!("{element}/force_identifier")) && e.contains("neither a force nor a torque"), "{e}");
}

#[test]
fn a_data_file_shorter_than_the_motion_is_an_error_naming_both_times() {
    let dir = tmp_dir("short");
    let t = read_table(&g10("subject01_walk_grf.mot")).unwrap();
    let keep: Vec<usize> = (0..t.time.len()).filter(|k| (0.6..=1.5).contains(&t.time[*k])).collect();
    let rows: Vec<Vec<f64>> = keep.iter().map(|k| t.columns.iter().map(|c| c[*k]).collect()).collect();
    let time: Vec<f64> = keep.iter().map(|k| t.time[*k]).collect();
    sinew::io::table::write_table(
        &dir.join("subject01_walk_grf.mot"),
        "short",
        sinew::io::table::TableKind::Storage,
        &t.labels,
        &time,
        &rows,
    )
    .unwrap();
    let x = dir.join("grf.xml");
    std::fs::copy(g10("subject01_walk_grf.xml"), &x).unwrap();
    // The data next to the problem file would win: the problem here is the bundled model, whose
    // folder has the full file, so read it from a copy of the model next to the short data.
    std::fs::copy(g10("subject01.osim"), dir.join("subject01.osim")).unwrap();
    let s =
        ProblemSource::read(&dir.join("subject01.osim")).unwrap().with_motion(&g10("subject01_walk_IK.mot"), Some(6.0));
    let s = ProblemSource { file: with_window(&s.file, Some(0.5), Some(1.9)).unwrap(), path: s.path };
    let e = err_text(s.with_external_loads(Some(&x), None).validate());
    assert!(e.contains("data_file") && e.contains("0.6") && e.contains("1.5"), "{e}");
    assert!(e.contains("0.49999") && e.contains("1.89999"), "the motion's frames: {e}");
}

#[test]
fn the_whole_walk_with_its_ground_reactions_loads_although_its_first_frame_is_before_the_data() {
    // Regression: OpenSim's filter puts the walk's frames on its own grid, the first at
    // −5e-7 s, half a microsecond before the ground reactions' first sample (0 s); the check
    // refused the whole walk with its own data ("shorter than the motion's frames").
    let s = ProblemSource::read(&g10("subject01.osim")).unwrap().with_motion(&g10("subject01_walk_IK.mot"), Some(6.0));
    let p = s.with_external_loads(Some(&g10("subject01_walk_grf.xml")), None).validate().unwrap();
    let id = sinew::run::inverse_dynamics::inverse_dynamics(&p).unwrap();
    let (first, last) = (id.time[0], *id.time.last().unwrap());
    assert!(first < 0.0 && first > -1e-6, "the first frame {first}");
    assert!(last < 2.5 && last > 2.5 - 1e-5, "the last frame {last}");
    assert!(id.generalized_force.iter().flatten().all(|x| x.is_finite()));
}

#[test]
fn relative_paths_from_the_working_directory_find_the_loads_data() {
    // Regression: with every path relative (as the README's commands give them), the data file
    // found next to the XML was joined to the model's folder a second time ("…/gait10dof18musc/
    // tests/data/opensim/gait10dof18musc/subject01_walk_grf.mot: cannot read").
    let dir = tmp_dir("relative");
    let g = "tests/data/opensim/gait10dof18musc";
    let o = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["inverse-dynamics", &format!("{g}/subject01.osim"), "--motion", &format!("{g}/subject01_walk_IK.mot")])
        .args(["--lowpass-hz", "6", "--external-loads", &format!("{g}/subject01_walk_grf.xml"), "--no-plots"])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read_table(&dir.join("inverse_dynamics.sto")).unwrap().time.len(), 151);
}

#[test]
fn ignored_and_switched_off_parts_of_a_load_file_are_noted() {
    let x = edited_xml("legacy", |s| {
        s.replace(
            "<groups />",
            "<groups />\n<external_loads_model_kinematics_file>ik.mot</external_loads_model_kinematics_file>\n\
             <lowpass_cutoff_frequency_for_load_kinematics>2</lowpass_cutoff_frequency_for_load_kinematics>",
        )
        .replacen("<isDisabled>false</isDisabled>", "<isDisabled>true</isDisabled>", 1)
    });
    let p = walk(Some(&x)).unwrap();
    let notes = p.notes.join("\n");
    assert!(notes.contains("external_loads_model_kinematics_file") && notes.contains("ignored"), "{notes}");
    assert!(notes.contains("lowpass_cutoff_frequency_for_load_kinematics"), "{notes}");
    assert!(notes.contains("ExternalForce[right] is switched off"), "{notes}");
    assert_eq!(p.loads.items.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(), ["left"]);
    // The legacy fields change nothing (OpenSim 4.6 measured the same): with the right foot
    // back on, the loads are those of the plain file.
    let x = edited_xml("legacy-on", |s| {
        s.replace("<groups />", "<groups />\n<lowpass_cutoff_frequency_for_load_kinematics>2</lowpass_cutoff_frequency_for_load_kinematics>")
    });
    assert_eq!(walk(Some(&x)).unwrap().loads, walk(Some(&g10("subject01_walk_grf.xml"))).unwrap().loads);
}

#[test]
fn gait2392s_right_foot_takes_the_left_foots_torque_columns_as_opensim_does() {
    let x = sinew::io::external_loads::read_external_loads(&data("gait2392/foot_floor_loads.xml"), &data("gait2392"))
        .unwrap();
    let torque = |i: usize| match &x.forces[i].1 {
        sinew::io::loads::LoadSpec::ExternalForce { torque_identifier, .. } => torque_identifier.clone(),
        _ => None,
    };
    assert_eq!(x.forces.len(), 2);
    assert_eq!(torque(0).as_deref(), Some("left_foot_torque_"), "right_foot as written in the tutorial file");
    assert_eq!(torque(1).as_deref(), Some("left_foot_torque_"));
}

#[test]
fn a_problem_file_names_its_external_loads_and_the_json_form_is_the_same_load() {
    let dir = tmp_dir("json");
    for f in ["subject01.osim", "subject01_walk_IK.mot", "subject01_walk_grf.mot", "subject01_walk_grf.xml"] {
        std::fs::copy(g10(f), dir.join(f)).unwrap();
    }
    let mut file = ProblemSource::read(&dir.join("subject01.osim")).unwrap().file;
    file.reference = sinew::io::problem::ReferenceSpec::Motion {
        file: "subject01_walk_IK.mot".into(),
        lowpass_hz: Some(6.0),
        lowpass_order: None,
        t_start: Some(0.5),
        t_end: Some(1.9),
    };
    let mut xml_form = file.clone();
    xml_form.external_loads = Some("subject01_walk_grf.xml".into());
    let path = dir.join("walk.json");
    std::fs::write(&path, serde_json::to_string(&xml_form).unwrap()).unwrap();
    let a = Problem::from_file(&path).unwrap();
    assert!(
        a.inputs.contains(&dir.join("subject01_walk_grf.mot"))
            && a.inputs.contains(&dir.join("subject01_walk_grf.xml"))
    );
    // The same two forces written out in the problem's `loads`.
    let mut json_form = file;
    json_form.loads = serde_json::from_value(json!([
        {"kind": "external_force", "name": "right", "applied_to_body": "calcn_r", "force_identifier": "ground_force_v",
         "point_identifier": "ground_force_p", "torque_identifier": "ground_torque_", "data_file": "subject01_walk_grf.mot"},
        {"kind": "external_force", "name": "left", "applied_to_body": "calcn_l", "force_identifier": "1_ground_force_v",
         "point_identifier": "1_ground_force_p", "torque_identifier": "1_ground_torque_", "data_file": "subject01_walk_grf.mot"}
    ]))
    .unwrap();
    std::fs::write(&path, serde_json::to_string(&json_form).unwrap()).unwrap();
    let b = Problem::from_file(&path).unwrap();
    assert_eq!(a.loads, b.loads);
}

#[test]
fn inverse_dynamics_cli_writes_opensims_table_summary_and_figure_and_inspect_shows_the_loads() {
    let dir = tmp_dir("cli");
    let osim = g10("subject01.osim");
    let o = sinew(&[
        "inverse-dynamics",
        osim.to_str().unwrap(),
        "--motion",
        g10("subject01_walk_IK.mot").to_str().unwrap(),
        "--lowpass-hz",
        "6",
        "--t-start",
        "0.5",
        "--t-end",
        "1.9",
        "--external-loads",
        g10("subject01_walk_grf.xml").to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = read_table(&dir.join("inverse_dynamics.sto")).unwrap();
    assert_eq!(t.labels, read_table(&data("oracle/g10_grf.sto")).unwrap().labels);
    assert_eq!(t.in_degrees(), Some(false));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["frames"], 85);
    assert_eq!(v["floating_base"]["body"], "pelvis");
    assert!(v["mean_us_per_frame"].as_f64().unwrap() > 0.0);
    assert_eq!(&std::fs::read(dir.join("inverse_dynamics.png")).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("floating base (pelvis) residuals") && text.contains("pelvis_ty_force"), "{text}");

    // inspect --json: the loads' generalized forces at a state and time; the data's first row at
    // t = 0 (a model without a motion reference is on the data's clock).
    let q = ["0"; 10].join(",");
    let o = sinew(&[
        "inspect",
        osim.to_str().unwrap(),
        "--q",
        &q,
        "--t",
        "0",
        "--external-loads",
        g10("subject01_walk_grf.xml").to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let right = &v["loads"][0];
    assert_eq!(right["name"], "right");
    assert_eq!(right["kind"], "external_force");
    let f: Vec<f64> = serde_json::from_value(right["force"].clone()).unwrap();
    assert!((f[0] - 101.5119767).abs() < 1e-9 && (f[1] - 745.4661142).abs() < 1e-9, "{f:?}");
    assert_eq!(right["generalized_force"].as_array().unwrap().len(), 10);
    // Without loads the JSON has no `loads` key (unchanged output).
    let o = sinew(&["inspect", osim.to_str().unwrap(), "--q", &q, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v.get("loads").is_none());
}

#[test]
fn a_window_outside_the_motion_is_an_error_naming_both_times() {
    let s = ProblemSource::read(&g10("subject01.osim")).unwrap().with_motion(&g10("subject01_walk_IK.mot"), None);
    let file = with_window(&s.file, Some(-0.2), Some(1.0)).unwrap();
    let e = Problem::from_parsed(&file, &s.path).unwrap_err();
    let e = match e {
        SinewError::Invalid { .. } => e.to_string(),
        other => panic!("{other}"),
    };
    assert!(e.contains("t_start") && e.contains("-0.2") && e.contains("2.5"), "{e}");
}
