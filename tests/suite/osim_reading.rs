//! Reading OpenSim files as OpenSim reads them (issues 29, 30, 31): the XML (names with `::`,
//! empty elements, `Inf`, comments, OpenSim 3 headers and layout, bounded nesting), disabled and
//! malformed elements, joints in any file order, dropped joints welded, the import defaults,
//! actuators (of a model and of OpenSim actuator files) and the actuation test.

use sinew::control::PerJoint;
use sinew::io::actuators::ActuatorSpec;
use sinew::io::osim::{import_file, import_str, read_actuator_file, Import, ImportOptions};
use sinew::io::problem::schema::ProblemFile;
use sinew::model::{ActuatorKind, FunctionSpec};
use sinew::Problem;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(name)
}

fn text_of(name: &str) -> String {
    std::fs::read_to_string(data(name)).unwrap()
}

fn import(text: &str) -> Import {
    import_str(text, Path::new("m.osim"), &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn import_err(text: &str) -> String {
    match import_str(text, Path::new("m.osim"), &ImportOptions::default()) {
        Ok(_) => panic!("import should fail"),
        Err(e) => e.to_string(),
    }
}

fn json(p: &ProblemFile) -> String {
    serde_json::to_string(p).unwrap()
}

/// `text` with the first `from` replaced by `to` (which must occur).
fn with(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

/// A problem from an import. The models here are checked for their mechanics, not their
/// controller: until the Lyapunov solve is exact for every gain (issue 29), other gains are
/// tried when the default ones have no solution.
fn validated(file: ProblemFile, path: &Path) -> Problem {
    let mut last = None;
    for (kp, kd) in [(4.0, 4.0), (9.0, 6.0), (1.0, 2.0), (16.0, 10.0)] {
        let mut f = file.clone();
        f.controller.kp = PerJoint::Uniform(kp);
        f.controller.kd = PerJoint::Uniform(kd);
        match Problem::from_parsed(&f, path) {
            Ok(p) => return p,
            Err(e) => last = Some(e),
        }
    }
    panic!("{}", last.unwrap())
}

#[test]
fn names_with_colons_empty_elements_infinities_and_comments_read_as_in_opensim() {
    let arm = text_of("arm26.osim");
    let base = import(&arm);
    // A contact force whose parameter set is called `HuntCrossleyForce::ContactParametersSet`.
    let contact = "<HuntCrossleyForce name=\"foot_floor\"><appliesForce>true</appliesForce>\
        <HuntCrossleyForce::ContactParametersSet name=\"contact_parameters\"><objects>\
        <HuntCrossleyForce::ContactParameters><stiffness>1e8</stiffness><dissipation>Inf</dissipation>\
        </HuntCrossleyForce::ContactParameters></objects></HuntCrossleyForce::ContactParametersSet>\
        <transition_velocity>0.1</transition_velocity></HuntCrossleyForce>";
    let t = with(&arm, "<Thelen2003Muscle name=\"TRIlong\">", &format!("{contact}<Thelen2003Muscle name=\"TRIlong\">"));
    // Empty elements are the property's default; comments inside text and between elements.
    let t = with(&t, "<default_value>0</default_value>", "<default_value></default_value>");
    let t = with(&t, "<mass>1.8645719999999999</mass>", "<mass><!-- kg -->1.8645719999999999<!-- done --></mass>");
    let t = with(&t, "<pennation_angle_at_optimal>0</pennation_angle_at_optimal>", "<pennation_angle_at_optimal/>");
    let t = with(
        &t,
        "<OpenSimDocument Version=\"40000\">",
        "<!-- before --><OpenSimDocument Version=\"40000\"><!-- after -->",
    );
    let imp = import(&t);
    let mut mine = imp.problem.clone();
    mine.description = base.problem.description.clone();
    assert_eq!(json(&mine), json(&base.problem), "only the skipped contact force differs");
    let skipped = imp.summary.skipped.join("; ");
    assert!(skipped.contains("ForceSet/objects/HuntCrossleyForce[foot_floor] (HuntCrossleyForce)"), "{skipped}");
}

#[test]
fn deep_nesting_is_a_clean_error_with_its_line_even_inside_credits() {
    let arm = text_of("arm26.osim");
    let deep = format!("{}{}", "<x>".repeat(20_000), "</x>".repeat(20_000));
    let t = with(&arm, "<credits>", &format!("<credits>\n\n{deep}"));
    let e = import_err(&t);
    let line = arm[..arm.find("<credits>").unwrap()].lines().count() + 2;
    assert!(e.contains(&format!("nesting deeper than 256 levels at line {line}")), "{e}");
    assert!(e.contains("not well-formed XML"), "{e}");
}

#[test]
fn a_deep_multiplier_chain_reads_without_recursion_as_one_factor() {
    let arm = text_of("arm26.osim");
    let (a, b) = (arm.find("<LinearFunction name=\"function\">").unwrap(), arm.find("</LinearFunction>").unwrap());
    let lin = &arm[a..b + "</LinearFunction>".len()];
    let depth = 100;
    let chain = format!(
        "{}{lin}{}",
        "<MultiplierFunction><function>".repeat(depth),
        "</function><scale>1.01</scale></MultiplierFunction>".repeat(depth)
    );
    let imp = import(&format!("{}{chain}{}", &arm[..a], &arm[b + "</LinearFunction>".len()..]));
    let f = imp.problem.joints.iter().find_map(|j| j.function.clone()).expect("the chained axis has a function");
    let FunctionSpec::Multiplier { scale, function } = f else { panic!("{f:?}") };
    assert!((scale - 1.01f64.powi(depth as i32)).abs() < 1e-12, "{scale}");
    assert!(matches!(*function, FunctionSpec::Linear { .. }), "{function:?}");
    // A problem file nested far deeper is refused by the JSON reader, not a stack overflow.
    let deep = format!(
        "{}{{\"type\": \"constant\", \"value\": 1}}{}",
        "{\"type\": \"multiplier\", \"scale\": 1, \"function\": ".repeat(5000),
        "}".repeat(5000)
    );
    let mut f = imp.problem.clone();
    f.joints[0].function = None;
    let text = json(&f).replacen("\"joints\":[{", &format!("\"joints\":[{{\"function\":{deep},"), 1);
    let e = Problem::from_json_str(&text, Path::new("deep.json")).unwrap_err().to_string();
    assert!(e.contains("recursion limit"), "{e}");
}

#[test]
fn a_disabled_muscle_is_left_out_and_listed_as_opensim_ignores_it() {
    let arm = text_of("arm26.osim");
    let at = arm.find("<Thelen2003Muscle name=\"TRIlong\">").unwrap();
    let rest = with(&arm[at..], "<appliesForce>true</appliesForce>", "<appliesForce>false</appliesForce>");
    let imp = import(&format!("{}{rest}", &arm[..at]));
    assert!(!imp.problem.muscles.iter().any(|m| m.name == "TRIlong"));
    assert_eq!(imp.problem.muscles.len(), 5);
    let disabled = imp.summary.disabled.join("; ");
    assert!(disabled.contains("Thelen2003Muscle[TRIlong]"), "{disabled}");
    assert!(imp.problem.description.contains("appliesForce false"), "{}", imp.problem.description);
    // OpenSim 3's `isDisabled`.
    let rest = with(&arm[at..], "<appliesForce>true</appliesForce>", "<isDisabled>true</isDisabled>");
    assert_eq!(import(&format!("{}{rest}", &arm[..at])).problem.muscles.len(), 5);
}

#[test]
fn a_malformed_range_is_an_error_naming_the_element() {
    let arm = text_of("arm26.osim");
    let e = import_err(&with(&arm, "<range>-1.5707963300000001 3.1415926500000002</range>", "<range>abc</range>"));
    assert!(e.contains("Coordinate[r_shoulder_elev]") && e.contains("<range> must hold numbers"), "{e}");
    let e = import_err(&with(&arm, "<range>-1.5707963300000001 3.1415926500000002</range>", "<range>0.5</range>"));
    assert!(e.contains("Coordinate[r_shoulder_elev]") && e.contains("needs 2 numbers"), "{e}");
    // A path wrap's range that does not parse is not "the whole path".
    let e = import_err(&with(&arm, "<range>-1 -1</range>", "<range>1 x</range>"));
    assert!(e.contains("PathWrap[TRIlong-wrap-cylinder1]") && e.contains("<range>"), "{e}");
    // An unbounded range is no range.
    let imp = import(&with(&arm, "<range>-1.5707963300000001 3.1415926500000002</range>", "<range>-Inf Inf</range>"));
    assert_eq!(imp.problem.coordinates[0].range, None);
}

#[test]
fn a_flag_that_is_not_a_boolean_reads_as_opensim_reads_it_with_a_warning() {
    // OpenSim 4.6 reads `<locked>yes</locked>` as false (only `true`, any case, and `1` are true).
    let arm = text_of("arm26.osim");
    let imp = import(&with(&arm, "<locked>false</locked>", "<locked>yes</locked>"));
    assert_eq!(imp.summary.coordinates, ["r_shoulder_elev", "r_elbow_flex"]);
    let w = imp.summary.warnings.join("; ");
    assert!(w.contains("Coordinate[r_shoulder_elev]/locked") && w.contains("read as false, as OpenSim does"), "{w}");
    assert!(imp.summary.to_text().contains("WARNING"));
    let imp = import(&with(&arm, "<locked>false</locked>", "<locked> TRUE </locked>"));
    assert_eq!(imp.summary.locked, ["r_shoulder_elev"]);
}

#[test]
fn an_imported_model_defaults_to_the_qp_resolver_and_the_activation_cost() {
    let imp = import(&text_of("arm26.osim"));
    assert_eq!(imp.problem.resolver.kind, sinew::ResolverKind::Qp);
    assert_eq!(imp.problem.static_optimization.cost, sinew::static_opt::StaticOptCost::Activation);
}

#[test]
fn joints_listed_in_any_order_import_as_the_tree_they_form() {
    let leg = text_of("leg6dof9musc.osim");
    let (a, b) = (leg.find("<JointSet").unwrap(), leg.find("</JointSet>").unwrap());
    let set = &leg[a..b];
    let (o, c) = (set.find("<objects>").unwrap() + "<objects>".len(), set.rfind("</objects>").unwrap());
    // Split the joint elements at their start tags and reverse them.
    let body = &set[o..c];
    let mut starts: Vec<usize> = ["<CustomJoint ", "<PinJoint ", "<WeldJoint ", "<SliderJoint "]
        .iter()
        .flat_map(|t| body.match_indices(t).map(|(i, _)| i).collect::<Vec<_>>())
        .collect();
    starts.sort();
    assert!(starts.len() >= 4, "{starts:?}");
    let mut parts: Vec<&str> = starts.windows(2).map(|w| &body[w[0]..w[1]]).collect();
    parts.push(&body[*starts.last().unwrap()..]);
    parts.reverse();
    let reversed = format!("{}{}{}{}", &leg[..a + o], parts.concat(), &set[c..], &leg[b..]);
    let (x, y) = (import(&reversed).problem, import(&leg).problem);
    let order = |p: &ProblemFile| p.coordinates.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
    assert_ne!(order(&x), order(&y), "the file order decides the order of q");
    let px = validated(x, Path::new("x.osim"));
    let py = validated(y, Path::new("y.osim"));
    // The same mechanics: M and the lengths at the same named posture.
    let names = py.model.tree.coordinate_names();
    let qy: Vec<f64> = (0..names.len()).map(|k| 0.1 * k as f64 - 0.2).collect();
    let xn = px.model.tree.coordinate_names();
    let qx: Vec<f64> = xn.iter().map(|n| qy[names.iter().position(|m| m == n).unwrap()]).collect();
    let (lx, ly) = (px.model.muscle_lengths(&qx), py.model.muscle_lengths(&qy));
    assert!((lx - ly).amax() < 1e-12);
    let g = |p: &Problem, q: &[f64]| p.model.dynamics(q, &vec![0.0; q.len()]).gravity;
    let (gx, gy) = (g(&px, &qx), g(&py, &qy));
    for (k, n) in names.iter().enumerate() {
        assert!((gy[k] - gx[xn.iter().position(|m| m == n).unwrap()]).abs() < 1e-9, "{n}");
    }
}

#[test]
fn skip_unsupported_welds_the_body_of_a_dropped_joint() {
    let arm = text_of("arm26.osim");
    let a = arm.find("<CustomJoint name=\"r_elbow\">").unwrap();
    let b = a + arm[a..].find("</CustomJoint>").unwrap();
    let elbow = &arm[a..b];
    let st = (elbow.find("<SpatialTransform").unwrap(), elbow.find("</SpatialTransform>").unwrap() + 19);
    let ellipsoid = format!(
        "<EllipsoidJoint name=\"r_elbow\">{}<radii_x_y_z>0.01 0.02 0.03</radii_x_y_z>{}</EllipsoidJoint>",
        &elbow["<CustomJoint name=\"r_elbow\">".len()..st.0],
        &elbow[st.1..]
    );
    let t = format!("{}{ellipsoid}{}", &arm[..a], &arm[b + "</CustomJoint>".len()..]);
    let e = import_err(&t);
    assert!(e.contains("JointSet/objects/EllipsoidJoint[r_elbow]") && e.contains("EllipsoidJoint"), "{e}");
    let imp = import_str(&t, Path::new("m.osim"), &ImportOptions { skip_unsupported: true }).unwrap();
    assert_eq!(imp.summary.coordinates, ["r_shoulder_elev"]);
    assert!(imp.summary.locked.contains(&"r_elbow_flex".to_string()));
    assert!(imp.summary.dropped.iter().any(|d| d.contains("EllipsoidJoint[r_elbow]")), "{:?}", imp.summary.dropped);
    assert!(imp.problem.description.contains("r_elbow: dropped and welded at its frames"));
    let joint = imp.problem.joints.iter().find(|j| j.name == "r_elbow").expect("a weld");
    assert_eq!(joint.kind, sinew::model::JointKind::Fixed);
    let p = Problem::from_parsed(&imp.problem, Path::new("m.osim")).unwrap();
    assert_eq!(p.model.dof(), 1);
}

/// The double pendulum in OpenSim 3's layout: each joint inside its child body.
const DOUBLE_PENDULUM_V3: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="30000">
<Model name="double_pendulum"><gravity>0 -9.8066499999999994 0</gravity><credits>Ajay Seth, Ayman Habib</credits>
<BodySet><objects>
<Body name="ground"><mass>0</mass><mass_center>0 0 0</mass_center><inertia_xx>0</inertia_xx><inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz></Body>
<Body name="rod1"><mass>1</mass><mass_center>0 0 0</mass_center>
 <inertia_xx>0</inertia_xx><inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz><inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz><inertia_yz>0</inertia_yz>
 <Joint><PinJoint name="pin1"><parent_body>ground</parent_body><location_in_parent>0 1.1000000000000001 0</location_in_parent>
 <orientation_in_parent>0 0 0</orientation_in_parent><location>0 0.5 0</location><orientation>0 0 0</orientation>
 <CoordinateSet><objects><Coordinate name="q1"><motion_type>rotational</motion_type><default_value>-0.78539815999999996</default_value>
 <range>-1.5707963300000001 1.5707963300000001</range><locked>false</locked></Coordinate></objects></CoordinateSet>
 <reverse>false</reverse></PinJoint></Joint></Body>
<Body name="rod2"><mass>1</mass><mass_center>0 0 0</mass_center>
 <inertia_xx>0</inertia_xx><inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz>
 <Joint><PinJoint name="pin2"><parent_body>rod1</parent_body><location_in_parent>0 0 0</location_in_parent>
 <orientation_in_parent>0 0 0</orientation_in_parent><location>0 0.5 0</location><orientation>0 0 0</orientation>
 <CoordinateSet><objects><Coordinate name="q2"><default_value>-1.0471975499999999</default_value>
 <range>-1.5707963300000001 1.5707963300000001</range></Coordinate></objects></CoordinateSet></PinJoint></Joint></Body>
</objects></BodySet>
<ForceSet><objects>
<CoordinateActuator name="Torq1"><isDisabled>false</isDisabled><min_control>-Inf</min_control><max_control>Inf</max_control><coordinate>q1</coordinate><optimal_force>1</optimal_force></CoordinateActuator>
<CoordinateActuator name="Torq2"><isDisabled>false</isDisabled><min_control>-Inf</min_control><max_control>Inf</max_control><coordinate>q2</coordinate><optimal_force>1</optimal_force></CoordinateActuator>
</objects></ForceSet></Model></OpenSimDocument>
"#;

#[test]
fn the_double_pendulum_imports_with_its_coordinate_actuators_in_either_layout() {
    let v4 = import_file(&data("double_pendulum.osim"), &ImportOptions::default()).unwrap();
    assert_eq!(v4.summary.coordinates, ["q1", "q2"]);
    assert_eq!(
        v4.problem.actuators,
        [
            ActuatorSpec::CoordinateActuator {
                name: "Torq1".into(),
                coordinate: "q1".into(),
                optimal_force: 1.0,
                min_control: None,
                max_control: None
            },
            ActuatorSpec::CoordinateActuator {
                name: "Torq2".into(),
                coordinate: "q2".into(),
                optimal_force: 1.0,
                min_control: None,
                max_control: None
            },
        ]
    );
    let p = Problem::from_parsed(&v4.problem, &data("double_pendulum.osim")).unwrap();
    // Actuated by its two CoordinateActuators alone (no muscles): nothing is undriven.
    assert_eq!(p.model.n_muscles(), 0);
    sinew::run::actuation::check_actuated(&p).unwrap();
    let v3 = import(DOUBLE_PENDULUM_V3);
    let q = [0.3, -0.7];
    let p3 = Problem::from_parsed(&v3.problem, Path::new("v3.osim")).unwrap();
    let (d3, d4) = (p3.model.dynamics(&q, &[0.5, 1.0]), p.model.dynamics(&q, &[0.5, 1.0]));
    assert!((d3.mass_matrix - d4.mass_matrix).amax() < 1e-15 && (d3.gravity - d4.gravity).amax() < 1e-15);
    assert_eq!(v3.problem.actuators, v4.problem.actuators);
    // Without its actuators nothing drives it.
    let mut bare = v4.problem.clone();
    bare.actuators.clear();
    let e = sinew::run::actuation::check_actuated(&Problem::from_parsed(&bare, Path::new("dp.json")).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("under-actuated") && e.contains("q1, q2"), "{e}");
}

#[test]
fn the_gait_model_names_its_undriven_coordinates_until_its_reserve_file_is_added() {
    let path = data("gait10dof18musc/subject01.osim");
    let imp = import_file(&path, &ImportOptions::default()).unwrap();
    let p = validated(imp.problem.clone(), &path);
    let e = sinew::run::actuation::check_actuated(&p).unwrap_err().to_string();
    assert!(e.contains("coordinates pelvis_tilt, pelvis_tx, pelvis_ty, lumbar_extension at the default pose"), "{e}");
    assert!(e.contains("`actuators` list"), "{e}");
    let file = read_actuator_file(&data("gait10dof18musc/gait10dof_Reserve_Actuators.xml")).unwrap();
    let names: Vec<&str> = file.actuators.iter().map(|a| a.name()).collect();
    assert_eq!(names.len(), 10, "{names:?}");
    assert!(names.starts_with(&["FX", "FY", "MZ"]), "{names:?}");
    let mut with_reserves = imp.problem;
    with_reserves.actuators = file.actuators;
    let p = validated(with_reserves, &path);
    let fx = &p.actuators.items[0];
    let ActuatorKind::Point { body, point, force_is_global, point_is_global, direction } = &fx.kind else {
        panic!("{fx:?}")
    };
    assert_eq!(p.model.tree.bodies[*body].name, "pelvis");
    assert_eq!((point.x, *force_is_global, *point_is_global, direction.x), (-0.034, true, false, 1.0));
    assert_eq!((fx.min_control, fx.max_control), (f64::NEG_INFINITY, f64::INFINITY));
    sinew::run::actuation::check_actuated(&p).unwrap();
}

#[test]
fn the_gait2392_residual_file_reads_with_opensim_4_headers_and_drives_the_pelvis() {
    let file = read_actuator_file(&data("gait2392/gait2392_SO_weak_Residual_Actuators.xml")).unwrap();
    let names: Vec<&str> = file.actuators.iter().map(|a| a.name()).collect();
    assert_eq!(names, ["FX", "FY", "FZ", "MX", "MY", "MZ"], "the <defaults> are not actuators");
    let path = data("gait2392/subject01_simbody_adjusted.osim");
    let mut f = import_file(&path, &ImportOptions::default()).unwrap().problem;
    let e = sinew::run::actuation::check_actuated(&validated(f.clone(), &path)).unwrap_err().to_string();
    assert!(e.contains("pelvis_tilt, pelvis_list, pelvis_rotation, pelvis_tx, pelvis_ty, pelvis_tz"), "{e}");
    f.actuators = file.actuators;
    let p = validated(f, &path);
    let mz = p.actuators.items.iter().find(|a| a.name == "MZ").unwrap();
    assert_eq!((mz.min_control, mz.max_control), (-1000.0, 1000.0));
    sinew::run::actuation::check_actuated(&p).unwrap();
}

#[test]
fn an_actuator_file_with_another_element_is_an_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("sinew-actuators-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.xml");
    std::fs::write(
        &path,
        "<OpenSimDocument Version=\"40000\"><ForceSet name=\"r\"><objects>\
         <CoordinateActuator name=\"off\"><appliesForce>false</appliesForce><coordinate>x</coordinate></CoordinateActuator>\
         <Thelen2003Muscle name=\"m\"/></objects></ForceSet></OpenSimDocument>",
    )
    .unwrap();
    let e = read_actuator_file(&path).unwrap_err().to_string();
    assert!(e.contains("ForceSet/objects/Thelen2003Muscle[m]") && e.contains("unsupported actuator"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_actuators_are_errors_naming_the_field() {
    let base = import_file(&data("double_pendulum.osim"), &ImportOptions::default()).unwrap().problem;
    let cases: [(&str, &str, &str); 6] = [
        (r#"{"kind": "coordinate_actuator", "name": "a", "coordinate": "q9"}"#, "actuators[0].coordinate", "q9"),
        (r#"{"kind": "point_actuator", "name": "a", "body": "nowhere"}"#, "actuators[0].body", "unknown body"),
        (r#"{"kind": "point_actuator", "name": "a", "body": "ground"}"#, "actuators[0].body", "not `ground`"),
        (
            r#"{"kind": "point_actuator", "name": "a", "body": "rod1", "direction": [0, 0, 0]}"#,
            "actuators[0].direction",
            "zero",
        ),
        (
            r#"{"kind": "torque_actuator", "name": "a", "body_a": "rod1", "body_b": "rod1"}"#,
            "actuators[0].body_b",
            "cancel",
        ),
        (
            r#"{"kind": "coordinate_actuator", "name": "a", "coordinate": "q1", "min_control": 2, "max_control": 1}"#,
            "actuators[0].max_control",
            "below",
        ),
    ];
    for (spec, field, why) in cases {
        let mut f = base.clone();
        f.actuators = vec![serde_json::from_str(spec).unwrap()];
        let e = Problem::from_parsed(&f, Path::new("p.json")).unwrap_err().to_string();
        assert!(e.contains(&format!("field `{field}`")) && e.contains(why), "{spec}: {e}");
    }
    let mut f = base.clone();
    f.actuators.push(f.actuators[0].clone());
    let e = Problem::from_parsed(&f, Path::new("p.json")).unwrap_err().to_string();
    assert!(e.contains("actuators[2].name") && e.contains("unique"), "{e}");
}

#[cfg(feature = "cli")]
fn sinew(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

#[cfg(feature = "cli")]
#[test]
fn validate_names_the_undriven_coordinates_while_import_and_inspect_do_not_need_them() {
    let model = data("gait10dof18musc/subject01.osim");
    let model = model.to_str().unwrap();
    let out = sinew(&["validate", model]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("under-actuated") && err.contains("pelvis_tilt, pelvis_tx, pelvis_ty, lumbar_extension"),
        "{err}"
    );
    assert!(!err.contains("Lyapunov"), "{err}");
    let dir = std::env::temp_dir().join(format!("sinew-underactuated-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("gait.json");
    let out = sinew(&["import", model, "--out", json.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let q = "0,0,0.95,0.1,-0.2,0.05,0.1,-0.2,0.05,0";
    let out = sinew(&["inspect", model, "--q", q, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(feature = "cli")]
#[test]
fn a_20000_deep_model_is_a_clean_error_of_every_osim_command() {
    let dir = std::env::temp_dir().join(format!("sinew-deep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("deep.osim");
    let deep = format!("{}{}", "<x>".repeat(20_000), "</x>".repeat(20_000));
    std::fs::write(&path, with(&text_of("arm26.osim"), "<credits>", &format!("<credits>{deep}"))).unwrap();
    let p = path.to_str().unwrap();
    let out_json = dir.join("o.json");
    for args in
        [vec!["validate", p], vec!["import", p, "--out", out_json.to_str().unwrap()], vec!["inspect", p, "--q", "0,0"]]
    {
        let out = sinew(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("nesting deeper than 256 levels at line"), "{err}");
    }
    assert!(!out_json.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bad_coordinate_limit_is_an_error_naming_the_field() {
    let base = import_file(&data("elements/coordinate_limit_force.osim"), &ImportOptions::default()).unwrap().problem;
    assert_eq!(base.loads.len(), 2);
    let good = serde_json::to_value(&base.loads[0]).unwrap();
    for (key, value, field, why) in [
        ("coordinate", serde_json::json!("knee"), "loads[0].coordinate", "not an independent coordinate"),
        ("transition", serde_json::json!(0.0), "loads[0].transition", "> 0"),
        ("upper_stiffness", serde_json::json!(-1.0), "loads[0].upper_stiffness", "≥ 0"),
    ] {
        let mut v = good.clone();
        v[key] = value;
        let mut f = base.clone();
        f.loads = vec![serde_json::from_value(v).unwrap()];
        let e = Problem::from_parsed(&f, Path::new("p.json")).unwrap_err().to_string();
        assert!(e.contains(&format!("field `{field}`")) && e.contains(why), "{key}: {e}");
    }
}

#[test]
fn opensim_3_inertia_entries_take_the_six_digits_opensim_4_converts_them_to() {
    // OpenSim 4.6 reads bouncing_block's `<inertia_xx>0.53333333</inertia_xx>` as 0.533333.
    let t = with(
        DOUBLE_PENDULUM_V3,
        "<inertia_xx>0</inertia_xx><inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz><inertia_xy>0</inertia_xy>",
        "<inertia_xx>0.53333333</inertia_xx><inertia_yy>1.23456789e-7</inertia_yy><inertia_zz>0.53333333</inertia_zz><inertia_xy>0.0123456789</inertia_xy>",
    );
    let b = import(&t).problem.bodies.into_iter().find(|b| b.name == "rod1").unwrap();
    assert_eq!((b.inertia.ixx, b.inertia.iyy, b.inertia.ixy), (0.533333, 1.23457e-7, 0.0123457));
}

#[test]
fn joints_and_path_points_on_a_body_s_offset_frames_place_as_opensim_does() {
    // pin2 hangs from rod1's own offset frame `rod1_geom_frame_1` (0.25 m along y) instead
    // of rod1's origin: the same as a joint-local frame with that offset.
    let dp = text_of("double_pendulum.osim");
    let via_body = with(
        &dp,
        "<socket_parent_frame>/bodyset/rod1</socket_parent_frame>",
        "<socket_parent_frame>/bodyset/rod1/rod1_geom_frame_1</socket_parent_frame>",
    );
    let local = with(
        &with(&dp, "<socket_parent_frame>/bodyset/rod1</socket_parent_frame>", "<socket_parent_frame>rod1_up</socket_parent_frame>"),
        "<PhysicalOffsetFrame name=\"rod2_offset\">",
        "<PhysicalOffsetFrame name=\"rod1_up\"><socket_parent>/bodyset/rod1</socket_parent><translation>0 0.25 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame><PhysicalOffsetFrame name=\"rod2_offset\">",
    );
    let (a, b) = (import(&via_body).problem, import(&local).problem);
    let origins = |p: &ProblemFile| p.joints.iter().map(|j| j.origin).collect::<Vec<_>>();
    assert_eq!(origins(&a), origins(&b));
    assert_ne!(origins(&a), origins(&import(&dp).problem));
}

/// The rest of OpenSim's model collection (`tests/data/opensim/collection`, issue 31) imports
/// and validates with its coordinates and muscles, and the actuation test names exactly the
/// coordinates no muscle drives (floating bases, the free ball, the muscle-less arms); the CI
/// job compares each with OpenSim 4.6 (M, c, g, lengths, moment arms). The wrist's muscles are
/// `Schutte1993Muscle_Deprecated` (`tests/suite/schutte1993.rs`).
#[test]
fn the_rest_of_opensims_collection_imports_and_names_what_no_muscle_drives() {
    let pelvis = "pelvis_tilt, pelvis_list, pelvis_rotation, pelvis_tx, pelvis_ty, pelvis_tz";
    let arms = "arm_flex_r, arm_add_r, arm_rot_r, elbow_flex_r, pro_sup_r, arm_flex_l, arm_add_l, arm_rot_l, \
                elbow_flex_l, pro_sup_l";
    let cases: [(&str, usize, usize, Option<String>); 10] = [
        ("wrist", 10, 25, None),
        ("gait2392_millard2012muscle", 23, 92, Some(pelvis.into())),
        ("gait2354_simbody", 23, 54, Some(format!("{pelvis}, mtp_angle_r, mtp_angle_l"))),
        ("Hamner2010", 29, 92, Some(format!("{pelvis}, {arms}"))),
        ("SoccerKickingModel", 10, 9, Some("turn, ball_rx, ball_ry, ball_rz, ball_tx, ball_ty, ball_tz".into())),
        ("DynamicJumperModel", 19, 54, Some(pelvis.into())),
        ("ToyLandingModel", 15, 70, Some("pelvis_ty, pelvis_tz".into())),
        ("ToyKneeLigment_4.0", 6, 9, Some("pelvis_tx, pelvis_ty, pelvis_tz".into())),
        ("leg39", 6, 9, Some("pelvis_tx, pelvis_ty, pelvis_tz".into())),
        ("Tug_of_War_Millard", 1, 2, None),
    ];
    for (name, dof, muscles, undriven) in cases {
        let path = data(&format!("collection/{name}.osim"));
        let imp = import_file(&path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let p = validated(imp.problem, &path);
        assert_eq!((p.model.dof(), p.model.n_muscles()), (dof, muscles), "{name}");
        match (sinew::run::actuation::check_actuated(&p), undriven) {
            (Ok(()), None) => {}
            (Err(e), Some(list)) => {
                let e = e.to_string();
                assert!(e.contains(&format!("coordinates {list} at the default pose")), "{name}: {e}");
            }
            (r, u) => panic!("{name}: {r:?}, expected undriven {u:?}"),
        }
    }
}
