//! `sinew import`: the bundled problems re-import identically from their `.osim` files,
//! lengths and moment arms over wrap objects match OpenSim 4.6's recorded values, moment arms
//! equal −∂L/∂q of sinew's own lengths where the path is a geodesic, and every rejection
//! names the element and its XML path. (The comparison with OpenSim itself is tools/crosscheck/opensim_model.py.)

use sinew::io::osim::{import_file, import_str, ImportOptions};
use sinew::io::problem::ProblemSource;
use sinew::Problem;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(name)
}

fn reimport_matches_bundled(osim: &str, json: &str) {
    let imp = import_file(&data(osim), &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut text = serde_json::to_string_pretty(&imp.problem).unwrap();
    text.push('\n');
    let bundled = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("problems").join(json)).unwrap();
    assert!(text == bundled, "problems/{json} differs from a fresh import of {osim}: run `sinew import`");
    Problem::from_parsed(&imp.problem, Path::new(json)).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn arm26_reimports_identically_and_keeps_the_credit() {
    reimport_matches_bundled("arm26.osim", "arm26.json");
    let src = ProblemSource::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/arm26.json")).unwrap();
    assert!(src.file.description.contains("Holzbaur"), "{}", src.file.description);
    let p = src.validate().unwrap();
    assert_eq!(p.model.tree.coordinate_names(), ["r_shoulder_elev", "r_elbow_flex"]);
    let names: Vec<&str> = p.model.muscles.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]);
}

#[test]
fn leg6dof9musc_reimports_identically_without_the_patella_coordinate() {
    reimport_matches_bundled("leg6dof9musc.osim", "leg6dof9musc.json");
    let p = Problem::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/leg6dof9musc.json")).unwrap();
    let names = p.model.tree.coordinate_names();
    assert_eq!(names.len(), 6);
    assert!(!names.iter().any(|n| n == "knee_angle_pat_r"));
}

/// −∂L/∂q by central differences of sinew's own lengths, and (with `rates`) dR/dt by
/// differences along q̇, at states spread over the coordinate ranges, for the muscles whose
/// geometry `checked` accepts.
fn arms_are_minus_dl_dq(problem: &str, rates: bool, checked: &dyn Fn(&sinew::model::Geometry) -> bool) {
    check_arms(problem, true, rates, checked)
}

/// dR/dt by differences along q̇ (see [`arms_are_minus_dl_dq`]).
fn rates_are_exact(problem: &str, checked: &dyn Fn(&sinew::model::Geometry) -> bool) {
    check_arms(problem, false, true, checked)
}

fn check_arms(problem: &str, arms: bool, rates: bool, checked: &dyn Fn(&sinew::model::Geometry) -> bool) {
    check_arms_in(&Path::new(env!("CARGO_MANIFEST_DIR")).join("problems"), problem, arms, rates, checked)
}

fn check_arms_in(
    dir: &Path,
    problem: &str,
    arms: bool,
    rates: bool,
    checked: &dyn Fn(&sinew::model::Geometry) -> bool,
) {
    let src = ProblemSource::read(&dir.join(problem)).unwrap();
    let p = src.validate().unwrap();
    let m = &p.model;
    let n = m.dof();
    let ranges: Vec<[f64; 2]> =
        src.file.coordinates.iter().filter(|c| c.coupled.is_none()).map(|c| c.range.unwrap_or([-1.0, 1.0])).collect();
    let mut failures = Vec::new();
    for k in 0..12 {
        let q: Vec<f64> = (0..n)
            .map(|j| {
                let t = ((k * 7 + j * 3) % 13) as f64 / 12.0;
                ranges[j][0] + (ranges[j][1] - ranges[j][0]) * (0.05 + 0.9 * t)
            })
            .collect();
        let qd: Vec<f64> = (0..n).map(|j| 0.3 * ((j + k) as f64 * 1.3).sin()).collect();
        let kin = m.muscle_kinematics(&q, &qd);
        let h = 1e-6;
        for j in (0..n).filter(|_| arms) {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[j] += h;
            qm[j] -= h;
            let (lp, lm) = (m.muscle_lengths(&qp), m.muscle_lengths(&qm));
            for i in 0..m.n_muscles() {
                if !checked(&m.muscles[i].geometry) {
                    continue;
                }
                let fd = -(lp[i] - lm[i]) / (2.0 * h);
                let err = (fd - kin.moment_arms[(i, j)]).abs();
                if err >= 1e-6 {
                    failures.push(format!(
                        "{problem} {} d/dq{j} at {q:?}: fd {fd} vs {} ({err:.1e} m)",
                        m.muscles[i].name,
                        kin.moment_arms[(i, j)]
                    ));
                }
            }
        }
        if !rates {
            continue;
        }
        // dR/dt along q̇.
        let step: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
        let back: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
        let (rp, rm) = (m.moment_arms(&step), m.moment_arms(&back));
        let fd = (rp - rm) / (2.0 * h);
        let diff = fd - &kin.moment_arm_rate;
        let err = (0..m.n_muscles())
            .filter(|i| checked(&m.muscles[*i].geometry))
            .map(|i| diff.row(i).amax())
            .fold(0.0, f64::max);
        if err >= 1e-6 {
            failures.push(format!("{problem} dR/dt at {q:?}: worst |dR/dt − differences| {err:e} m/s"));
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn leg6dof9musc_moment_arms_are_minus_dl_dq() {
    arms_are_minus_dl_dq("leg6dof9musc.json", true, &|_| true);
}

#[test]
fn arm26_moment_arms_are_minus_dl_dq() {
    // BICshort, the one muscle without a wrap object; the wrapped ones are below.
    arms_are_minus_dl_dq("arm26.json", true, &|g| ellipsoids(g).1 == 0);
}

#[test]
fn arm26_moment_arm_rates_are_exact_over_the_wraps() {
    // Over a wrap the moment arms are OpenSim's (a unit tension along the straight
    // segments, see `wrapped_paths_match_opensim`), which are −∂L/∂q only for a geodesic,
    // but dR/dt is still their exact derivative along q̇.
    rates_are_exact("arm26.json", &|g| ellipsoids(g).1 > 0);
}

#[test]
fn with_exact_wrapping_cylinder_arms_are_minus_dl_dq() {
    // The helix geodesic (`wrapping: exact`) is stationary in its tangent points: BRA,
    // TRIlat and TRImed over the TRI cylinder.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/arm26.json");
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for m in doc["muscles"].as_array_mut().unwrap() {
        m["wrapping"] = serde_json::json!("exact");
    }
    let dir = std::env::temp_dir().join(format!("sinew-exact-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("arm26_exact.json"), doc.to_string()).unwrap();
    check_arms_in(&dir, "arm26_exact.json", true, true, &|g| ellipsoids(g) == (0, 1));
    std::fs::remove_dir_all(&dir).ok();
}

/// OpenSim 4.6's `getLength` and `computeMomentArm` of arm26's muscles wherever a wrap object
/// is active, at 80 random states (tests/data/opensim/arm26_wrap_reference.json, written by
/// tools/crosscheck/opensim_wrap_reference.py).
#[test]
fn wrapped_paths_match_opensim() {
    let text = std::fs::read_to_string(data("arm26_wrap_reference.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let p = Problem::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/arm26.json")).unwrap();
    let m = &p.model;
    assert_eq!(doc["coordinates"], serde_json::json!(m.tree.coordinate_names()));
    let mut worst = std::collections::BTreeMap::<String, (f64, f64, usize)>::new();
    for r in doc["records"].as_array().unwrap() {
        let q: Vec<f64> = r["q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let i = m.muscle_index(r["muscle"].as_str().unwrap()).unwrap();
        let (lengths, arms) = (m.muscle_lengths(&q), m.moment_arms(&q));
        let dl = (lengths[i] - r["length"].as_f64().unwrap()).abs();
        let da =
            r["arms"].as_array().unwrap().iter().enumerate().map(|(j, a)| (arms[(i, j)] - a.as_f64().unwrap()).abs());
        let da = da.fold(0.0, f64::max);
        let key = format!("{} over {}", r["muscle"].as_str().unwrap(), r["wraps"].as_str().unwrap());
        let w = worst.entry(key).or_insert((0.0, 0.0, 0));
        *w = (w.0.max(dl), w.1.max(da), w.2 + 1);
    }
    for (k, (dl, da, n)) in &worst {
        eprintln!("{k}: {n} states, length {dl:.1e} m, moment arms {da:.1e} m");
    }
    assert!(worst.len() >= 8 && worst.values().all(|w| w.2 >= 5), "{worst:?}");
    // The issue's tolerances: lengths 2e-5 m; moment arms 1e-5 m, 1e-4 m with an ellipsoid.
    for (k, (dl, da, _)) in &worst {
        let arm_tol = if k.contains("hh") { 1e-4 } else { 1e-5 };
        assert!(*dl <= 2e-5 && *da <= arm_tol, "{k}: length {dl:e} m, moment arms {da:e} m");
    }
    // sinew computes OpenSim's own construction, not only within those tolerances.
    // Measured: every length and moment arm within 2.1e-15 m (before OpenSim's ellipsoid
    // iteration, chords and closest points and its cylinder tangency moves were reproduced:
    // 7.9e-5 m and 9.6e-5 m on TRIlong, 1.3e-5 m on BIClong; 4.6e-3 m before its cached
    // tangent positions).
    for (k, (dl, da, _)) in &worst {
        assert!(*dl <= 1e-12 && *da <= 1e-12, "{k}: length {dl:e} m, moment arms {da:e} m (reproduced to 1e-12 m)");
    }
}

#[test]
#[ignore = "open: TRIlong over the TRIlonghh ellipsoid and the TRIlongglen cylinder is up to 7.9e-5 m from OpenSim 4.6 in length: OpenSim's two-obstacle iteration amplifies the ellipsoid's 1e-5 m differences (its 1 mm chords, its tangent-point iteration) about fivefold per pass"]
fn two_obstacle_paths_match_opensim_to_the_issue_tolerance() {
    let text = std::fs::read_to_string(data("arm26_wrap_reference.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let p = Problem::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/arm26.json")).unwrap();
    let m = &p.model;
    for r in doc["records"].as_array().unwrap().iter().filter(|r| r["muscle"] == "TRIlong") {
        let q: Vec<f64> = r["q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let i = m.muscle_index("TRIlong").unwrap();
        let dl = (m.muscle_lengths(&q)[i] - r["length"].as_f64().unwrap()).abs();
        assert!(dl <= 2e-5, "TRIlong at {q:?}: {dl:e} m");
    }
}

/// `(ellipsoids, obstacles)` on a muscle's path.
fn ellipsoids(g: &sinew::model::Geometry) -> (usize, usize) {
    match g {
        sinew::model::Geometry::Wrapped { wraps, .. } => (
            wraps.iter().filter(|w| matches!(w.shape, sinew::model::path::wrap::WrapShape::Ellipsoid { .. })).count(),
            wraps.len(),
        ),
        _ => (0, 0),
    }
}

/// The arm26 model with one substitution in its XML.
#[test]
fn wrap_objects_on_ground_import_onto_a_welded_massless_frame() {
    // tests/data/opensim/ground_wrap.osim: a WrapCylinder on ground. OpenSim 4.6's
    // getLength and computeMomentArm at q = 0, 0.2, −0.2 rad (printed by OpenSim for this
    // file; a long wrap that turns negatively, so OpenSim's extra turn is in these numbers).
    let imp = import_file(&data("ground_wrap.osim"), &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let p = Problem::from_parsed(&imp.problem, Path::new("ground_wrap.json")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.model.tree.coordinate_names().len(), 1);
    let opensim =
        [(0.0, 0.6230367245549697, -0.05), (0.2, 0.6131639058906434, -0.05), (-0.2, 0.6329150962464999, -0.05)];
    for (q, length, arm) in opensim {
        let (l, r) = (p.model.muscle_lengths(&[q]), p.model.moment_arms(&[q]));
        assert!((l[0] - length).abs() < 1e-12 && (r[(0, 0)] - arm).abs() < 1e-12, "q = {q}: {} {}", l[0], r[(0, 0)]);
    }
    // The frame adds nothing to the dynamics: M is the arm's alone (1 kg at 0.1 m plus izz).
    let m = p.model.mass_matrix(&[0.3]);
    assert!((m[(0, 0)] - (0.01 + 1.0 * 0.1 * 0.1)).abs() < 1e-12, "{m}");
}

fn arm26_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(data("arm26.osim")).unwrap();
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

fn import_err(text: &str, skip: bool) -> String {
    match import_str(text, Path::new("m.osim"), &ImportOptions { skip_unsupported: skip }) {
        Ok(_) => panic!("import should fail"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_wrap_torus_is_an_error_naming_its_xml_path_unless_skipped() {
    let text = arm26_with(
        "<WrapCylinder name=\"TRI\">",
        "<WrapTorus name=\"tor\"><inner_radius>0.01</inner_radius><outer_radius>0.02</outer_radius></WrapTorus><WrapCylinder name=\"TRI\">",
    );
    let e = import_err(&text, false);
    assert!(e.contains("BodySet/objects/Body[r_humerus]/WrapObjectSet/objects/WrapTorus[tor]"), "{e}");
    assert!(e.contains("WrapTorus"), "{e}");
    let imp = import_str(&text, Path::new("m.osim"), &ImportOptions { skip_unsupported: true }).unwrap();
    assert!(imp.problem.description.contains("WrapTorus[tor]"), "{}", imp.problem.description);
    assert!(imp.summary.to_text().contains("WARNING"));
}

#[test]
fn an_unsupported_constraint_is_an_error_naming_it() {
    let text = arm26_with(
        "<ConstraintSet name=\"constraintset\">\n\t\t\t<objects />",
        "<ConstraintSet name=\"constraintset\"><objects><WeldConstraint name=\"glue\"></WeldConstraint></objects>",
    );
    let e = import_err(&text, false);
    assert!(e.contains("ConstraintSet/objects/WeldConstraint[glue]") && e.contains("constraint"), "{e}");
    let imp = import_str(&text, Path::new("m.osim"), &ImportOptions { skip_unsupported: true }).unwrap();
    assert!(imp.problem.description.contains("WeldConstraint[glue]"));
}

#[test]
fn a_path_point_on_a_missing_body_is_an_error_naming_the_point() {
    let text = std::fs::read_to_string(data("arm26.osim")).unwrap();
    let at = text.find("<PathPoint name=\"TRIlong-P2\">").unwrap();
    let rest = text[at..].replacen("/bodyset/r_humerus", "/bodyset/nowhere", 1);
    let text = format!("{}{rest}", &text[..at]);
    let e = import_err(&text, false);
    assert!(e.contains("PathPoint[TRIlong-P2]") && e.contains("nowhere"), "{e}");
}

#[test]
fn a_bad_function_is_an_error_naming_the_axis() {
    let text = std::fs::read_to_string(data("arm26.osim")).unwrap();
    let (a, b) = (text.find("<LinearFunction name=\"function\">").unwrap(), text.find("</LinearFunction>").unwrap());
    let text = format!(
        "{}<SimmSpline name=\"function\"><x>0 0</x><y>1 2</y></SimmSpline>{}",
        &text[..a],
        &text[b + "</LinearFunction>".len()..]
    );
    let e = import_err(&text, false);
    assert!(e.contains("TransformAxis[rotation1]/SimmSpline[function]") && e.contains("increasing"), "{e}");
    let text = arm26_with("<LinearFunction name=\"function\">", "<StepFunction name=\"function\">");
    let text = text.replacen("</LinearFunction>", "</StepFunction>", 1);
    let e = import_err(&text, false);
    assert!(e.contains("StepFunction") && e.contains("TransformAxis[rotation1]"), "{e}");
}

#[test]
fn a_function_of_several_coordinates_is_an_error() {
    let text = arm26_with(
        "<coordinates>r_shoulder_elev</coordinates>",
        "<coordinates>r_shoulder_elev r_elbow_flex</coordinates>",
    );
    let e = import_err(&text, false);
    assert!(e.contains("TransformAxis[rotation1]") && e.contains("several coordinates"), "{e}");
}

#[test]
fn an_opensim_3_header_reads_as_its_elements_say() {
    // Issue 31: the header's version is no reason to refuse a file whose elements sinew reads
    // (this test asserted the refusal before).
    let text = arm26_with("Version=\"40000\"", "Version=\"30000\"");
    let v3 = import_str(&text, Path::new("arm26.osim"), &ImportOptions::default()).unwrap();
    let v4 = import_file(&data("arm26.osim"), &ImportOptions::default()).unwrap();
    assert_eq!(serde_json::to_string(&v3.problem).unwrap(), serde_json::to_string(&v4.problem).unwrap());
}

#[test]
fn an_unsupported_joint_is_an_error_naming_it() {
    // (A `BallJoint` before issue 31, which made it supported.)
    let text = arm26_with("<WeldJoint name=\"offset\">", "<EllipsoidJoint name=\"offset\">");
    let text = text.replacen("</WeldJoint>", "</EllipsoidJoint>", 1);
    let e = import_err(&text, false);
    assert!(e.contains("JointSet/objects/EllipsoidJoint[offset]") && e.contains("unsupported"), "{e}");
}

#[test]
fn a_model_without_muscles_imports_and_can_be_inspected() {
    let text = std::fs::read_to_string(data("arm26.osim")).unwrap();
    let (a, b) = (text.find("<ForceSet name=\"forceset\">").unwrap(), text.find("</ForceSet>").unwrap());
    let text = format!("{}<ForceSet name=\"forceset\"><objects /></ForceSet>{}", &text[..a], &text[b + 11..]);
    let imp = import_str(&text, Path::new("m.osim"), &ImportOptions::default()).unwrap();
    assert!(imp.problem.muscles.is_empty());
    let p = Problem::from_parsed(&imp.problem, Path::new("m.json")).unwrap();
    let d = p.model.dynamics(&[0.3, 0.5], &[0.1, -0.2]);
    assert!(d.mass_matrix[(0, 0)] > 0.0);
}

#[test]
fn arm26_muscles_are_thelen2003_with_the_model_parameters_and_opensim_defaults() {
    let imp = import_file(&data("arm26.osim"), &ImportOptions::default()).unwrap();
    assert!(imp.summary.to_text().contains("thelen2003 (6 Thelen2003Muscle)"), "{}", imp.summary.to_text());
    let tri = &imp.problem.muscles[0];
    assert_eq!(tri.model, Some(sinew::model::CurveFamily::Thelen2003));
    let t = tri.thelen2003.expect("Thelen parameters");
    // Written in arm26.osim for TRIlong.
    assert_eq!(
        (t.fmax_tendon_strain, t.fmax_muscle_strain, t.kshape_active, t.kshape_passive, t.af, t.flen),
        (0.033, 0.6, 0.5, 4.0, 0.3, 1.8)
    );
    // Absent from the file: OpenSim 4.6's defaults (Thelen2003Muscle().get_minimum_activation() etc.).
    assert_eq!((t.minimum_activation, t.fv_linear_extrap_threshold), (0.01, 0.95));
    assert!((tri.v_max.unwrap() - 10.0 * 0.134).abs() < 1e-12);
    assert!(tri.strain_at_f_max.is_none());
    let p = Problem::from_parsed(&imp.problem, Path::new("arm26.json")).unwrap();
    assert_eq!(p.model.muscles[0].hill.family(), sinew::model::CurveFamily::Thelen2003);
}

/// TRIlong of arm26 as another OpenSim class, with `extra` property elements.
fn arm26_triceps_as(class: &str, extra: &str) -> String {
    let text = arm26_with("<Thelen2003Muscle name=\"TRIlong\">", &format!("<{class} name=\"TRIlong\">{extra}"));
    let at = text.find(&format!("<{class} name=\"TRIlong\">")).unwrap();
    let rest = text[at..].replacen("</Thelen2003Muscle>", &format!("</{class}>"), 1);
    format!("{}{rest}", &text[..at])
}

#[test]
fn degroote_and_millard_muscles_take_their_family_and_parameters() {
    let text = arm26_triceps_as(
        "DeGrooteFregly2016Muscle",
        "<tendon_strain_at_one_norm_force>0.06</tendon_strain_at_one_norm_force><active_force_width_scale>1.5</active_force_width_scale><fiber_damping>0.01</fiber_damping>",
    );
    let imp = import_str(&text, Path::new("m.osim"), &ImportOptions::default()).unwrap();
    let d = imp.problem.muscles[0].degroote2016.expect("DeGroote parameters");
    assert_eq!(imp.problem.muscles[0].model, Some(sinew::model::CurveFamily::DeGroote2016));
    assert_eq!((d.tendon_strain_at_one_norm_force, d.active_force_width_scale, d.fiber_damping), (0.06, 1.5, 0.01));
    assert_eq!(d.passive_fiber_strain_at_one_norm_force, 0.6); // OpenSim default
    Problem::from_parsed(&imp.problem, Path::new("m.json")).unwrap();

    let text = arm26_triceps_as(
        "Millard2012EquilibriumMuscle",
        "<fiber_damping>0.05</fiber_damping><ActiveForceLengthCurve name=\"a\"><max_norm_active_fiber_length>1.9</max_norm_active_fiber_length></ActiveForceLengthCurve><TendonForceLengthCurve name=\"t\"><strain_at_one_norm_force>0.05</strain_at_one_norm_force></TendonForceLengthCurve>",
    );
    let imp = import_str(&text, Path::new("m.osim"), &ImportOptions::default()).unwrap();
    let m = imp.problem.muscles[0].millard2012.expect("Millard parameters");
    assert_eq!(m.fiber_damping, 0.05);
    assert_eq!(m.active_force_length.max_norm_active_fiber_length, 1.9);
    assert_eq!(m.tendon_force_length.strain_at_one_norm_force, 0.05);
    // OpenSim's damped model zeroes the active curve's floor (its default 0.1).
    assert_eq!(m.active_force_length.minimum_value, 0.0);
    assert!(imp.problem.description.contains("damped model"), "{}", imp.problem.description);
    Problem::from_parsed(&imp.problem, Path::new("m.json")).unwrap();
}

#[test]
fn a_bad_family_parameter_is_an_error_naming_the_muscle() {
    let text = arm26_with("<Flen>1.8</Flen>", "<Flen>0.5</Flen>");
    let e = import_err(&text, false);
    assert!(e.contains("Thelen2003Muscle[TRIlong]") && e.contains("flen"), "{e}");
}

/// `wrapping: exact` measures TRIlong on its own final tangent points: at
/// q = (1.9652, 0.6362) OpenSim 4.6's `getLength` is 0.351113 m, while the same OpenSim path
/// measured on its final tangent points (summed by hand from `getCurrentPath`) is 0.346595 m.
#[test]
fn exact_wrapping_measures_the_path_on_its_final_tangent_points() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/arm26.json");
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let q = [1.9652, 0.6362];
    let length = |doc: &serde_json::Value| {
        let p = Problem::from_json_str(&doc.to_string(), &path).unwrap();
        p.model.muscle_lengths(&q)[p.model.muscle_index("TRIlong").unwrap()]
    };
    let opensim = length(&doc);
    for m in doc["muscles"].as_array_mut().unwrap() {
        if m["name"] == "TRIlong" {
            m["wrapping"] = serde_json::json!("exact");
        }
    }
    let exact = length(&doc);
    eprintln!("TRIlong: opensim {opensim:.6} m, exact {exact:.6} m");
    assert!((opensim - 0.351113).abs() < 1e-4, "{opensim}");
    assert!((exact - 0.346595).abs() < 1e-3, "{exact}");
}
