//! Wrapping obstacles (src/model/wrap.rs) on synthetic one-joint models with known answers,
//! under `wrapping: exact` (OpenSim 4.6's own cylinder is checked against OpenSim's numbers in
//! tests/suite/osim_import.rs):
//! a path from a point fixed to ground to a point on a body turning about `z` through the
//! obstacle's centre, so that the shortest wrapped path has a closed form independent of
//! sinew's tangent-point construction.
//!
//! * Cylinder (axis `z`, radius `r`): ends at distances `ρ₁, ρ₂` from the axis, heights
//!   `z₁, z₂`, azimuths `φ₁, φ₂`. The cylinder and its tangent planes unroll into a plane, so
//!   the geodesic is `L = √((d₁ + r θ + d₂)² + (z₂ − z₁)²)` with `dᵢ = √(ρᵢ² − r²)` and the
//!   wrap angle `θ = |φ₂ − φ₁| − acos(r/ρ₁) − acos(r/ρ₂)` (a helix on the surface); it wraps
//!   while `θ > 0`, else the path is straight.
//! * Sphere (radius `r`): ends at distances `D₁, D₂` from the centre, angle `γ` apart seen
//!   from it; the geodesic is the great circle in their plane,
//!   `L = √(D₁² − r²) + √(D₂² − r²) + r (γ − acos(r/D₁) − acos(r/D₂))` while the bracket is > 0.
//! * Ellipsoid: with equal semi-axes it is the sphere; with both ends in a symmetry plane the
//!   path is the planar ellipse arc (a geodesic by symmetry), compared with a fine polyline.
//!
//! Each is checked for the length, the moment arm `R = −dL/dq` (analytic and by central
//! differences), continuity of the length across the wrapped ↔ straight switch, and the
//! time derivatives on dual numbers.

use sinew::Problem;
use std::f64::consts::PI;
use std::path::Path;

/// A one-joint model: hinge about world `z` at the origin, muscle from `p_ground` (world) to
/// `p_body` (body frame), `wrap` (a JSON wrap object) on ground, quadrant as given.
fn model(wrap_shape: &str, quadrant: &str, p_ground: [f64; 3], p_body: [f64; 3]) -> Problem {
    Problem::from_parsed(&model_file(wrap_shape, quadrant, p_ground, p_body), Path::new("wrap_test.json"))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The file form of [`model`].
fn model_file(
    wrap_shape: &str,
    quadrant: &str,
    p_ground: [f64; 3],
    p_body: [f64; 3],
) -> sinew::io::problem::schema::ProblemFile {
    model_with_file("exact", wrap_shape, quadrant, p_ground, p_body)
}

/// [`model`] with the muscle's `wrapping` as given.
fn model_with(wrapping: &str, wrap_shape: &str, quadrant: &str, p_ground: [f64; 3], p_body: [f64; 3]) -> Problem {
    let file = model_with_file(wrapping, wrap_shape, quadrant, p_ground, p_body);
    Problem::from_parsed(&file, Path::new("wrap_test.json")).unwrap_or_else(|e| panic!("{e}"))
}

/// The file form of [`model_with`].
fn model_with_file(
    wrapping: &str,
    wrap_shape: &str,
    quadrant: &str,
    p_ground: [f64; 3],
    p_body: [f64; 3],
) -> sinew::io::problem::schema::ProblemFile {
    let text = format!(
        r#"{{
  "name": "wrap_test",
  "gravity": [0, -9.81, 0],
  "joints": [{{"name": "hinge", "kind": "revolute", "parent": "ground", "origin": [0, 0, 0], "axis": [0, 0, 1]}}],
  "bodies": [
    {{"name": "post", "joint": "hinge", "origin": [0, 0, 0], "mass": 1.0, "com": [0.1, 0, 0],
      "inertia": {{"ixx": 0.01, "iyy": 0.01, "izz": 0.01}}}}
  ],
  "muscles": [
    {{"name": "m", "f_max": 100, "l_opt": 0.1, "l_slack": 0.1,
      "path": [{{"body": "ground", "point": {p_ground:?}}}, {{"body": "post", "point": {p_body:?}}}],
      "wraps": [{{"object": "w"}}], "wrapping": "{wrapping}"}}
  ],
  "reference": {{"type": "step", "target_deg": [0]}}
}}"#
    );
    let mut file: sinew::io::problem::schema::ProblemFile = serde_json::from_str(&text).unwrap();
    // The obstacle on ground: a fixed joint carrying a massless-ish body with the wrap object.
    let extra = format!(
        r#"{{"name": "w", "shape": {wrap_shape}, "translation": [0, 0, 0], "xyz_body_rotation": [0, 0, 0], "quadrant": "{quadrant}", "active": true}}"#
    );
    let mut joints: Vec<sinew::io::problem::schema::JointSpec> =
        serde_json::from_str(r#"[{"name": "stand", "kind": "fixed", "parent": "ground", "origin": [0, 0, 0]}]"#)
            .unwrap();
    file.joints.append(&mut joints);
    let mut body: sinew::io::problem::schema::BodySpec = serde_json::from_str(
        r#"{"name": "base", "joint": "stand", "origin": [0, 0, 0], "mass": 0.001, "com": [0, 0, 0], "inertia": {"ixx": 1e-6, "iyy": 1e-6, "izz": 1e-6}}"#,
    )
    .unwrap();
    body.wrap_objects.push(serde_json::from_str(&extra).unwrap());
    file.bodies.push(body);
    file
}

/// Length (m) and moment arm (m) of the only muscle at angle `q` (rad).
fn length_and_arm(p: &Problem, q: f64) -> (f64, f64) {
    let k = p.model.muscle_kinematics(&[q], &[0.0]);
    (k.length[0], k.moment_arms[(0, 0)])
}

/// Checks sinew against `exact(q) -> L` over `qs`, the moment arm against the analytic
/// derivative (central differences of `exact`, step 1e-7) and against central differences
/// of sinew's own lengths, and dL/dt, dR/dt on dual numbers against differences along q̇.
fn agrees(p: &Problem, qs: &[f64], exact: impl Fn(f64) -> f64, tol_len: f64, what: &str) {
    for &q in qs {
        let (l, r) = length_and_arm(p, q);
        let le = exact(q);
        assert!((l - le).abs() < tol_len, "{what} at q = {q}: length {l} vs exact {le}");
        let h = 1e-7;
        let re = -(exact(q + h) - exact(q - h)) / (2.0 * h);
        assert!((r - re).abs() < 1e-6, "{what} at q = {q}: moment arm {r} vs exact {re}");
        let h = 1e-6;
        let fd = -(length_and_arm(p, q + h).0 - length_and_arm(p, q - h).0) / (2.0 * h);
        assert!((r - fd).abs() < 1e-6, "{what} at q = {q}: moment arm {r} vs −dL/dq {fd}");
        // Along q̇ = 0.7 rad/s: dL/dt = −R q̇ and dR/dt by differences of R.
        let qd = 0.7;
        let k = p.model.muscle_kinematics(&[q], &[qd]);
        assert!((k.length_rate[0] + r * qd).abs() < 1e-9, "{what} at q = {q}: dL/dt");
        let fd_rate = (length_and_arm(p, q + h * qd).1 - length_and_arm(p, q - h * qd).1) / (2.0 * h);
        let rate = k.moment_arm_rate[(0, 0)];
        assert!((rate - fd_rate).abs() < 1e-6, "{what} at q = {q}: dR/dt {rate} vs differences {fd_rate}");
    }
}

/// No jump in the length anywhere on a fine sweep (the wrap switches on and off inside it):
/// each step changes the length by at most |R| Δq plus a small curvature allowance.
fn continuous(p: &Problem, lo: f64, hi: f64, what: &str) -> usize {
    let n = 4000;
    let dq = (hi - lo) / n as f64;
    let mut switches = 0;
    let (mut l0, mut r0) = length_and_arm(p, lo);
    let mut wrapped0 = wrapped(p, lo);
    for k in 1..=n {
        let q = lo + dq * k as f64;
        let (l, r) = length_and_arm(p, q);
        let bound = 0.5 * (r0.abs() + r.abs()) * dq + 1e-7;
        assert!((l - l0).abs() <= bound, "{what}: length jumps by {} at q = {q} (allowed {bound})", l - l0);
        let w = wrapped(p, q);
        switches += (w != wrapped0) as usize;
        (l0, r0, wrapped0) = (l, r, w);
    }
    switches
}

/// Whether the path wraps at `q` (longer than the straight line between its ends).
fn wrapped(p: &Problem, q: f64) -> bool {
    let (l, _) = length_and_arm(p, q);
    let pts = p.model.muscles[0].geometry.points().unwrap();
    let (a, b) = (pts[0].local, pts[1].local);
    let b = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), q) * b;
    l > (b - a).norm() + 1e-12
}

#[test]
fn a_cylinder_wraps_along_the_helix_geodesic_and_switches_continuously() {
    let (r, p1, p2) = (0.02, [-0.06, 0.01, -0.03], [0.05, 0.02, 0.04]);
    let p = model(r#"{"type": "cylinder", "radius": 0.02, "length": 1.0}"#, "all", p1, p2);
    let exact = |q: f64| {
        let b = [p2[0] * q.cos() - p2[1] * q.sin(), p2[0] * q.sin() + p2[1] * q.cos(), p2[2]];
        let (rho1, rho2) = (p1[0].hypot(p1[1]), b[0].hypot(b[1]));
        let mut gap = (b[1].atan2(b[0]) - p1[1].atan2(p1[0])).rem_euclid(2.0 * PI);
        if gap > PI {
            gap = 2.0 * PI - gap;
        }
        let theta = gap - (r / rho1).acos() - (r / rho2).acos();
        let dz = b[2] - p1[2];
        if theta > 0.0 {
            let s = (rho1 * rho1 - r * r).sqrt() + r * theta + (rho2 * rho2 - r * r).sqrt();
            s.hypot(dz)
        } else {
            ((b[0] - p1[0]).powi(2) + (b[1] - p1[1]).powi(2) + dz * dz).sqrt()
        }
    };
    let qs: Vec<f64> = (0..40).map(|k| -1.4 + 2.6 * k as f64 / 39.0).collect();
    agrees(&p, &qs, exact, 1e-12, "cylinder");
    assert!(qs.iter().any(|&q| wrapped(&p, q)) && qs.iter().any(|&q| !wrapped(&p, q)));
    assert!(continuous(&p, -1.4, 1.2, "cylinder") >= 1, "the sweep should cross the contact");
}

#[test]
fn a_sphere_wraps_along_the_great_circle_and_switches_continuously() {
    let (r, p1, p2) = (0.025, [-0.07, 0.01, 0.02], [0.06, 0.015, -0.01]);
    let p = model(r#"{"type": "sphere", "radius": 0.025}"#, "all", p1, p2);
    let exact = |q: f64| great_circle(r, p1, p2, q);
    let qs: Vec<f64> = (0..40).map(|k| -1.4 + 2.6 * k as f64 / 39.0).collect();
    agrees(&p, &qs, exact, 1e-12, "sphere");
    assert!(qs.iter().any(|&q| wrapped(&p, q)) && qs.iter().any(|&q| !wrapped(&p, q)));
    assert!(continuous(&p, -1.4, 1.2, "sphere") >= 1, "the sweep should cross the contact");
}

/// The great-circle geodesic over a sphere of radius `r` at the origin from `p1` to `p2`
/// turned by `q` about `z` (straight when the segment misses the sphere).
fn great_circle(r: f64, p1: [f64; 3], p2: [f64; 3], q: f64) -> f64 {
    let a = nalgebra::Vector3::from(p1);
    let b = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), q) * nalgebra::Vector3::from(p2);
    let (d1, d2) = (a.norm(), b.norm());
    let gamma = a.angle(&b);
    let theta = gamma - (r / d1).acos() - (r / d2).acos();
    if theta > 0.0 {
        (d1 * d1 - r * r).sqrt() + (d2 * d2 - r * r).sqrt() + r * theta
    } else {
        (b - a).norm()
    }
}

#[test]
fn an_ellipsoid_with_equal_axes_is_the_sphere() {
    let (r, p1, p2) = (0.025, [-0.07, 0.01, 0.02], [0.06, 0.015, -0.01]);
    let p = model(r#"{"type": "ellipsoid", "dimensions": [0.025, 0.025, 0.025]}"#, "all", p1, p2);
    let qs: Vec<f64> = (0..30).map(|k| -1.2 + 2.2 * k as f64 / 29.0).collect();
    for &q in &qs {
        let (l, _) = length_and_arm(&p, q);
        let le = great_circle(r, p1, p2, q);
        assert!((l - le).abs() < 1e-9, "ellipsoid as sphere at q = {q}: {l} vs {le}");
    }
    assert!(continuous(&p, -1.4, 1.2, "ellipsoid as sphere") >= 1);
}

#[test]
fn an_ellipsoid_wraps_along_the_ellipse_of_its_symmetry_plane() {
    // Both ends in the plane z = 0 of an ellipsoid with semi-axes (a, b, c), c the largest:
    // the closest surface points of the chord stay in that plane (so OpenSim's wrapping
    // plane is z = 0) and the path around the ellipse (x/a)² + (y/b)² = 1 is shorter than
    // any path over the z poles, so the planar arc is the geodesic. (With c the smallest,
    // the shortest path goes over the pole and leaves the plane.)
    let (a, b) = (0.035, 0.02);
    let (p1, p2) = ([-0.08, 0.01, 0.0], [0.07, 0.012, 0.0]);
    let p = model(r#"{"type": "ellipsoid", "dimensions": [0.035, 0.02, 0.045]}"#, "all", p1, p2);
    // Independent answer: the shortest path around the ellipse (x/a)² + (y/b)² = 1 from
    // p1 to p2 on the side the segment crosses, from a fine polygon of the ellipse: the
    // convex hull of the polygon and the two ends, minus the direct chord.
    let exact = |q: f64| {
        let e = nalgebra::Vector2::new;
        let x1 = e(p1[0], p1[1]);
        let x2 = e(p2[0] * q.cos() - p2[1] * q.sin(), p2[0] * q.sin() + p2[1] * q.cos());
        taut_around_ellipse(a, b, x1, x2)
    };
    let qs: Vec<f64> = (0..25).map(|k| -0.5 + 0.9 * k as f64 / 24.0).collect();
    for &q in &qs {
        let (l, _) = length_and_arm(&p, q);
        let le = exact(q);
        assert!((l - le).abs() < 2e-7, "ellipsoid at q = {q}: {l} vs polygon {le}");
    }
    assert!(qs.iter().any(|&q| wrapped(&p, q)) && qs.iter().any(|&q| !wrapped(&p, q)));
}

/// The same ellipsoid model swept finely: the length must not jump where the path starts or
/// stops wrapping. The sweep starts above q ≈ −0.294 rad, where the chord crosses the
/// ellipsoid's centre and the path flips to the other side of the ellipsoid (the side the
/// chord passes): there OpenSim 4.6's own length jumps by 1.18e-4 m (a `WrapEllipsoid`,
/// quadrant `all`, on this model), and sinew's jumps with it.
#[test]
fn an_ellipsoid_path_switches_continuously_between_wrapped_and_straight() {
    let (p1, p2) = ([-0.08, 0.01, 0.0], [0.07, 0.012, 0.0]);
    let p = model(r#"{"type": "ellipsoid", "dimensions": [0.035, 0.02, 0.045]}"#, "all", p1, p2);
    assert!(wrapped(&p, -0.28) && !wrapped(&p, 0.4));
    assert!(continuous(&p, -0.28, 0.4, "ellipsoid") >= 1);
}

/// The length of a taut string from `x1` to `x2` around the ellipse `(x/a)² + (y/b)² = 1`
/// on the side the straight segment crosses (the straight segment if it misses): the
/// tangent vertices of a 50 000-gon inscribed in the ellipse seen from each end, and the
/// ellipse's arc between them, on the shorter side.
fn taut_around_ellipse(a: f64, b: f64, x1: nalgebra::Vector2<f64>, x2: nalgebra::Vector2<f64>) -> f64 {
    let n = 50_000;
    let inside = |x: &nalgebra::Vector2<f64>| (x.x / a).powi(2) + (x.y / b).powi(2) < 1.0;
    // Does the segment cross the ellipse?
    let crosses = (1..1000).any(|k| inside(&(x1 + (x2 - x1) * (k as f64 / 1000.0))));
    if !crosses {
        return (x2 - x1).norm();
    }
    // Side: the normal of the segment pointing away from the ellipse's bulk on the
    // crossing side is the side whose arc the string takes (the shorter one).
    let d = (x2 - x1).normalize();
    let nrm = nalgebra::Vector2::new(-d.y, d.x);
    let mut best = f64::INFINITY;
    for sgn in [1.0, -1.0] {
        // Polygon points on this side of the line, and the hull of {x1, x2, those points}:
        // for a convex curve, the taut path is x1 → tangent → arc → tangent → x2.
        let pts: Vec<nalgebra::Vector2<f64>> = (0..n)
            .map(|k| {
                let t = 2.0 * PI * k as f64 / n as f64;
                nalgebra::Vector2::new(a * t.cos(), b * t.sin())
            })
            .filter(|p| (p - x1).dot(&nrm) * sgn > 0.0)
            .collect();
        // Tangent points: from x1, the polygon vertex maximising the angle off the chord on
        // this side; likewise from x2.
        let ang = |from: &nalgebra::Vector2<f64>, to: &nalgebra::Vector2<f64>, p: &nalgebra::Vector2<f64>| {
            let u = (to - from).normalize();
            let v = p - from;
            (v.dot(&nrm) * sgn).atan2(v.dot(&u))
        };
        let t1 = pts.iter().cloned().max_by(|p, q| ang(&x1, &x2, p).total_cmp(&ang(&x1, &x2, q))).unwrap();
        let t2 = pts.iter().cloned().max_by(|p, q| ang(&x2, &x1, p).total_cmp(&ang(&x2, &x1, q))).unwrap();
        // Arc between t1 and t2 on this side, integrated along the ellipse.
        let mut arc = 0.0;
        let (ta, tb) = (a_param(a, b, &t1), a_param(a, b, &t2));
        let mid = nalgebra::Vector2::new(a * (0.5 * (ta + tb)).cos(), b * (0.5 * (ta + tb)).sin());
        let (lo, hi) = if (mid - x1).dot(&nrm) * sgn > 0.0 {
            (ta.min(tb), ta.max(tb))
        } else {
            (ta.max(tb), ta.min(tb) + 2.0 * PI)
        };
        let steps = 100_000;
        let mut prev = nalgebra::Vector2::new(a * lo.cos(), b * lo.sin());
        for k in 1..=steps {
            let t = lo + (hi - lo) * k as f64 / steps as f64;
            let cur = nalgebra::Vector2::new(a * t.cos(), b * t.sin());
            arc += (cur - prev).norm();
            prev = cur;
        }
        best = best.min((t1 - x1).norm() + arc + (x2 - t2).norm());
    }
    best
}

/// The ellipse parameter of a point on it.
fn a_param(a: f64, b: f64, p: &nalgebra::Vector2<f64>) -> f64 {
    (p.y / b).atan2(p.x / a).rem_euclid(2.0 * PI)
}

#[test]
fn a_one_sided_cylinder_wraps_the_long_way_when_the_segment_passes_the_other_side() {
    // The segment passes the axis on the −y side; quadrant +y sends the path round +y.
    let (r, p1, p2) = (0.02, [-0.06, -0.01, 0.0], [0.06, -0.01, 0.0]);
    let both = model(r#"{"type": "cylinder", "radius": 0.02, "length": 1.0}"#, "all", p1, p2);
    let plus = model(r#"{"type": "cylinder", "radius": 0.02, "length": 1.0}"#, "+y", p1, p2);
    let minus = model(r#"{"type": "cylinder", "radius": 0.02, "length": 1.0}"#, "-y", p1, p2);
    let (l_all, _) = length_and_arm(&both, 0.0);
    let (l_minus, _) = length_and_arm(&minus, 0.0);
    let (l_plus, _) = length_and_arm(&plus, 0.0);
    // Around −y (the short way) and around +y (the long way), in closed form.
    let rho: f64 = 0.06f64.hypot(0.01);
    let d = (rho * rho - r * r).sqrt();
    let az = (0.01f64 / 0.06).atan(); // each end's azimuth below the x axis
    let short = 2.0 * d + r * (PI - 2.0 * az - 2.0 * (r / rho).acos());
    let long = 2.0 * d + r * (PI + 2.0 * az - 2.0 * (r / rho).acos());
    assert!((l_all - short).abs() < 1e-12 && (l_minus - short).abs() < 1e-12, "{l_all} {l_minus} vs {short}");
    assert!((l_plus - long).abs() < 1e-12, "{l_plus} vs {long}");
}

#[test]
fn opensims_long_cylinder_wrap_takes_a_full_turn_too_many_when_it_turns_negatively() {
    // OpenSim 4.6 takes a long wrap as 2π − θ of the signed short angle θ: right when the
    // short way turns about +z, a full turn too far when it turns about −z. Mirror images
    // then differ. The OpenSim lengths below are printed by OpenSim 4.6 for this geometry
    // (a WrapCylinder of radius 0.05 m and length 1 m at the origin, quadrant +x, the only
    // wrap of a two-point path); `wrapping: opensim` reproduces them, `exact` is symmetric.
    let cyl = r#"{"type": "cylinder", "radius": 0.05, "length": 1.0}"#;
    let (a1, a2) = ([-0.1, 0.02, 0.03], [-0.1, -0.02, -0.04]);
    let (b1, b2) = ([-0.1, -0.02, 0.03], [-0.1, 0.02, -0.04]);
    let opensim = |p1, p2| length_and_arm(&model_with("opensim", cyl, "+x", p1, p2), 0.0).0;
    let exact = |p1, p2| length_and_arm(&model_with("exact", cyl, "+x", p1, p2), 0.0).0;
    assert!((opensim(a1, a2) - 0.378918821).abs() < 1e-9, "{}", opensim(a1, a2));
    assert!((opensim(b1, b2) - 0.623036725).abs() < 1e-9, "{}", opensim(b1, b2));
    assert!((exact(a1, a2) - exact(b1, b2)).abs() < 1e-15, "{} {}", exact(a1, a2), exact(b1, b2));
    assert!(exact(a1, a2) < opensim(b1, b2) - 0.2);
}

#[test]
fn an_inactive_obstacle_or_a_range_without_the_segment_leaves_the_path_straight() {
    let (p1, p2) = ([-0.06, 0.01, -0.03], [0.05, 0.02, 0.04]);
    let base = model_file(r#"{"type": "cylinder", "radius": 0.02, "length": 1.0}"#, "all", p1, p2);
    let p = Problem::from_parsed(&base, Path::new("w.json")).unwrap();
    let straight = (nalgebra::Vector3::from(p2) - nalgebra::Vector3::from(p1)).norm();
    assert!(length_and_arm(&p, 0.0).0 > straight + 1e-6);
    let mut file = base.clone();
    file.bodies[1].wrap_objects[0].active = false;
    let off = Problem::from_parsed(&file, Path::new("w.json")).unwrap();
    assert!((length_and_arm(&off, 0.0).0 - straight).abs() < 1e-15);
    // A cylinder too short to reach the path: no wrap.
    let mut file = base.clone();
    file.bodies[1].wrap_objects[0].shape =
        sinew::io::problem::schema::WrapShapeSpec::Cylinder { radius: 0.02, length: 0.01 };
    file.bodies[1].wrap_objects[0].translation = [0.0, 0.0, 0.3];
    let short = Problem::from_parsed(&file, Path::new("w.json")).unwrap();
    assert!((length_and_arm(&short, 0.0).0 - straight).abs() < 1e-15);
}

#[test]
fn the_wrapped_path_kernel_allocates_nothing_once_warm() {
    // Arm26: cylinders and ellipsoids, one and three obstacles per path.
    let p = Problem::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/arm26.json")).unwrap();
    let mut ws = sinew::model::Workspace::new(&p.model);
    let states: Vec<[f64; 2]> = (0..40).map(|k| [-1.5 + 0.11 * k as f64, 0.05 * k as f64]).collect();
    for q in &states {
        p.model.evaluate_into(q, &[0.3, -0.2], &mut ws);
    }
    let before = crate::common::allocations();
    for q in &states {
        p.model.evaluate_into(q, &[0.3, -0.2], &mut ws);
    }
    let after = crate::common::allocations();
    assert_eq!(after - before, 0, "allocations in {} wrapped evaluations", states.len());
}
