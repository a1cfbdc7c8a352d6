//! The muscles of a problem file: the defaults, each muscle's Hill parameters and curve
//! family, and its path (points, conditional and moving points, wraps) or constant moment
//! arms, validated into [`Muscle`]s.

use super::checks::{body_fixed_xyz, check_name, check_parallel, names, Ctx};
use super::schema::{MuscleDefaults, MuscleSpec, ProblemFile, WrapObjectSpec};
use super::tree::TreeParts;
use crate::error::FieldError;
use crate::error::Result;
use crate::model::curves::{Millard2012, Schutte1993};
use crate::model::{
    AuthorsCurves, CoordinateFunction, CurveFamily, Curves, Geometry, HillMuscle, Muscle, OpenSimCurves, OpenSimFamily,
    PathPoint, PointKind, Tree, GROUND,
};
use nalgebra::{Matrix3, Vector3};

/// Validate the muscles of `file` on the validated tree `t`.
pub(super) fn validate(cx: &Ctx, file: &ProblemFile, t: &TreeParts) -> Result<Vec<Muscle>> {
    let d = &file.muscle_defaults;
    validate_defaults(cx, d)?;
    let mut muscles: Vec<Muscle> = Vec::new();
    for (i, ms) in file.muscles.iter().enumerate() {
        let f = format!("muscles[{i}]");
        check_name(cx, &format!("{f}.name"), &ms.name)?;
        if ms.name == crate::model::ALL_MUSCLES {
            return Err(cx.err(format!("{f}.name"), "`*` stands for every muscle and cannot name one"));
        }
        if muscles.iter().any(|m| m.name == ms.name) {
            return Err(cx.err(format!("{f}.name"), format!("duplicate muscle name `{}`", ms.name)));
        }
        let hill = hill_muscle(cx, d, ms, &f)?;
        let geometry = geometry(cx, ms, &f, t)?;
        muscles.push(Muscle { name: ms.name.clone(), geometry, hill });
    }
    check_zero_length(cx, &t.tree, &muscles)?;
    Ok(muscles)
}

/// The defaults shared by the muscles (`muscle_defaults`).
fn validate_defaults(cx: &Ctx, d: &MuscleDefaults) -> Result<()> {
    cx.positive("muscle_defaults.strain_at_f_max", d.strain_at_f_max)?;
    cx.positive("muscle_defaults.force_length_width", d.force_length_width)?;
    cx.positive("muscle_defaults.fv_shape_a", d.fv_shape_a)?;
    cx.positive("muscle_defaults.v_max_per_l_opt", d.v_max_per_l_opt)?;
    if !(d.fv_g_max.is_finite() && d.fv_g_max > 1.0) {
        return Err(cx.err("muscle_defaults.fv_g_max", "must be finite and > 1"));
    }
    if let Some(pe) = d.parallel_element {
        check_parallel(cx, "muscle_defaults.parallel_element", &pe)?;
    }
    d.thelen2003.validate().map_err(|e| e.within("muscle_defaults.thelen2003").in_file(cx.path))?;
    d.degroote2016.validate().map_err(|e| e.within("muscle_defaults.degroote2016").in_file(cx.path))?;
    d.millard2012.validate().map_err(|e| e.within("muscle_defaults.millard2012").in_file(cx.path))?;
    d.schutte1993.validate().map_err(|e| e.within("muscle_defaults.schutte1993").in_file(cx.path))?;
    Ok(())
}

/// The Hill parameters and curve family of muscle `ms` (field `f`, e.g. `muscles[3]`).
fn hill_muscle(cx: &Ctx, d: &MuscleDefaults, ms: &MuscleSpec, f: &str) -> Result<HillMuscle> {
    let family_err = |at: &str, e: FieldError| e.within(at).in_file(cx.path);
    let l_opt = cx.positive(&format!("{f}.l_opt"), ms.l_opt)?;
    if let Some(pe) = ms.parallel_element {
        check_parallel(cx, &format!("{f}.parallel_element"), &pe)?;
    }
    let family = ms.model.unwrap_or(d.model);
    let pennation_rad = match ms.pennation_deg {
        Some(p) if family != CurveFamily::Authors => {
            if !(p.is_finite() && (0.0..90.0).contains(&p)) {
                return Err(cx.err(format!("{f}.pennation_deg"), format!("must be in [0, 90), got {p}")));
            }
            p.to_radians()
        }
        _ => 0.0,
    };
    let given = [
        ("thelen2003", ms.thelen2003.is_some(), CurveFamily::Thelen2003),
        ("degroote2016", ms.degroote2016.is_some(), CurveFamily::DeGroote2016),
        ("millard2012", ms.millard2012.is_some(), CurveFamily::Millard2012),
        ("schutte1993", ms.schutte1993.is_some(), CurveFamily::Schutte1993),
    ];
    for (key, set, fam) in given {
        if set && fam != family {
            return Err(
                cx.err(format!("{f}.{key}"), format!("is for `{key}` muscles, this one is `{}`", family.name()))
            );
        }
    }
    if family != CurveFamily::Authors {
        for (key, set) in
            [("strain_at_f_max", ms.strain_at_f_max.is_some()), ("parallel_element", ms.parallel_element.is_some())]
        {
            if set {
                return Err(cx.err(
                    format!("{f}.{key}"),
                    format!(
                        "belongs to the `authors` family; `{}` muscles take their tendon and passive curves from `{}`",
                        family.name(),
                        family.name()
                    ),
                ));
            }
        }
    }
    let opensim = |family: OpenSimFamily| Curves::OpenSim(OpenSimCurves { family, pennation_rad });
    let curves = match family {
        CurveFamily::Thelen2003 => {
            let p = ms.thelen2003.unwrap_or(d.thelen2003);
            p.validate().map_err(|e| family_err(&format!("{f}.thelen2003"), e))?;
            opensim(OpenSimFamily::Thelen2003(p))
        }
        CurveFamily::DeGroote2016 => {
            let p = ms.degroote2016.unwrap_or(d.degroote2016);
            p.validate().map_err(|e| family_err(&format!("{f}.degroote2016"), e))?;
            opensim(OpenSimFamily::DeGroote2016(p))
        }
        CurveFamily::Millard2012 => {
            let p = ms.millard2012.unwrap_or(d.millard2012);
            let m = Millard2012::new(&p).map_err(|e| family_err(&format!("{f}.millard2012"), e))?;
            opensim(OpenSimFamily::Millard2012(Box::new(m)))
        }
        CurveFamily::Schutte1993 => {
            let p = ms.schutte1993.as_ref().unwrap_or(&d.schutte1993);
            let m = Schutte1993::new(p).map_err(|e| family_err(&format!("{f}.schutte1993"), e))?;
            opensim(OpenSimFamily::Schutte1993(Box::new(m)))
        }
        CurveFamily::Authors => Curves::Authors(AuthorsCurves {
            strain_at_f_max: match ms.strain_at_f_max {
                Some(v) => cx.positive(&format!("{f}.strain_at_f_max"), v)?,
                None => d.strain_at_f_max,
            },
            force_length_width: d.force_length_width,
            fv_shape_a: d.fv_shape_a,
            fv_g_max: d.fv_g_max,
            parallel: ms.parallel_element.or(d.parallel_element),
        }),
    };
    let hill = HillMuscle {
        f_max: cx.positive(&format!("{f}.f_max"), ms.f_max)?,
        l_opt,
        l_slack: cx.positive(&format!("{f}.l_slack"), ms.l_slack)?,
        v_max: match (&curves, ms.v_max) {
            // Schutte normalises velocity by `L_opt/time_scale` (see the family's docs).
            (Curves::OpenSim(OpenSimCurves { family: OpenSimFamily::Schutte1993(s), .. }), v) => {
                if v.is_some() {
                    return Err(cx.err(
                        format!("{f}.v_max"),
                        "a `schutte1993` muscle's maximum velocity is l_opt / schutte1993.time_scale; leave v_max out",
                    ));
                }
                l_opt / s.params.time_scale
            }
            (_, Some(v)) => cx.positive(&format!("{f}.v_max"), v)?,
            (_, None) => d.v_max_per_l_opt * l_opt,
        },
        curves,
    };
    if let Some(p) = ms.pennation_deg {
        cx.finite(&format!("{f}.pennation_deg"), p)?;
    }
    Ok(hill)
}

/// The path (points, wraps) or constant moment arms of muscle `ms` (field `f`).
fn geometry(cx: &Ctx, ms: &MuscleSpec, f: &str, t: &TreeParts) -> Result<Geometry> {
    let TreeParts { tree, body_index, wrap_objects, coords, known_bodies } = t;
    let n = tree.dof();
    let geometry = match (&ms.path, &ms.constant_moment_arms) {
        (Some(_), Some(_)) | (None, None) => {
            return Err(cx.err(f, "give exactly one of `path` and `constant_moment_arms`"))
        }
        (Some(path), None) => {
            if path.len() < 2 {
                return Err(cx.err(format!("{f}.path"), "needs at least two points"));
            }
            let mut pts = Vec::new();
            for (k, pp) in path.iter().enumerate() {
                let pf = format!("{f}.path[{k}]");
                let local = cx.vec3(&format!("{pf}.point"), pp.point)?;
                let (frame, origin, rotation) = if pp.body == GROUND {
                    (None, Vector3::zeros(), Matrix3::identity())
                } else {
                    let b = &tree.bodies[*body_index.get(&pp.body).ok_or_else(|| {
                        cx.err(format!("{pf}.body"), format!("unknown body `{}` (known: {})", pp.body, known_bodies))
                    })?];
                    (Some(b.joint), b.origin, b.rotation.unwrap_or_else(Matrix3::identity))
                };
                let kind = match (&pp.conditional, &pp.moving) {
                    (Some(_), Some(_)) => {
                        return Err(cx.err(&pf, "a point is either `conditional` or `moving`, not both"))
                    }
                    (None, None) => PointKind::Fixed,
                    (Some(c), None) => {
                        let field = format!("{pf}.conditional");
                        let (coordinate, function) =
                            coords.resolve(cx, &format!("{field}.coordinate"), &c.coordinate)?;
                        let [lo, hi] = c.range;
                        cx.finite(&format!("{field}.range[0]"), lo)?;
                        cx.finite(&format!("{field}.range[1]"), hi)?;
                        if lo > hi {
                            return Err(cx.err(format!("{field}.range"), format!("lo {lo} > hi {hi}")));
                        }
                        PointKind::Conditional { coordinate, function, lo, hi }
                    }
                    (None, Some(m)) => {
                        let mut axes = Vec::new();
                        for (name, ax) in [("x", &m.x), ("y", &m.y), ("z", &m.z)] {
                            let field = format!("{pf}.moving.{name}");
                            let g = CoordinateFunction::from_spec(&ax.function)
                                .map_err(|why| cx.err(format!("{field}.function"), why))?;
                            axes.push(match (&ax.coordinate, g.constant_value()) {
                                (_, Some(v)) => (None, CoordinateFunction::Constant(v)),
                                (None, None) => {
                                    return Err(cx.err(
                                        format!("{field}.coordinate"),
                                        "a non-constant function needs a coordinate",
                                    ))
                                }
                                (Some(c), None) => {
                                    let (ci, inner) = coords.resolve(cx, &format!("{field}.coordinate"), c)?;
                                    match ci {
                                        Some(ci) => (Some(ci), CoordinateFunction::compose(g, inner)),
                                        None => (None, CoordinateFunction::Constant(g.value(inner.value(0.0)))),
                                    }
                                }
                            });
                        }
                        let axes: [(Option<usize>, CoordinateFunction); 3] = axes.try_into().expect("three axes");
                        PointKind::Moving { axes: Box::new(axes), origin, rotation }
                    }
                };
                pts.push(PathPoint { frame, local: origin + rotation * local, kind });
            }
            let mut wraps = Vec::new();
            for (k, w) in ms.wraps.iter().enumerate() {
                let wf = format!("{f}.wraps[{k}]");
                let Some((body, spec)) = wrap_objects.get(&w.object) else {
                    return Err(cx.err(
                        format!("{wf}.object"),
                        format!("unknown wrap object `{}` (known: {})", w.object, names(wrap_objects.keys())),
                    ));
                };
                let range = match w.range {
                    None => None,
                    Some([a, b]) => {
                        if a < 1 || b < a || b > path.len() {
                            return Err(cx.err(
                                format!("{wf}.range"),
                                format!("must satisfy 1 ≤ first ≤ last ≤ {} (1-based), got [{a}, {b}]", path.len()),
                            ));
                        }
                        Some((a - 1, b - 1))
                    }
                };
                wraps.push(wrap_of(cx, tree, *body, spec, range)?);
            }
            if wraps.is_empty() {
                Geometry::Path(pts)
            } else {
                Geometry::Wrapped { points: pts, wraps, wrapping: ms.wrapping.unwrap_or_default() }
            }
        }
        (None, Some(c)) => {
            if c.moment_arms.len() != n {
                return Err(cx.err(
                    format!("{f}.constant_moment_arms.moment_arms"),
                    format!("has {} values, the model has {n} coordinates", c.moment_arms.len()),
                ));
            }
            for (k, r) in c.moment_arms.iter().enumerate() {
                cx.finite(&format!("{f}.constant_moment_arms.moment_arms[{k}]"), *r)?;
            }
            Geometry::ConstantArms {
                length_at_zero: cx.positive(&format!("{f}.constant_moment_arms.length_at_zero"), c.length_at_zero)?,
                moment_arms: c.moment_arms.clone(),
            }
        }
    };
    Ok(geometry)
}

/// Zero-length paths: every segment of a path of fixed points, at `q = 0`.
fn check_zero_length(cx: &Ctx, tree: &Tree, muscles: &[Muscle]) -> Result<()> {
    let n = tree.dof();
    let q0 = vec![0.0; n];
    let frames = tree.frames(&q0);
    for (i, mu) in muscles.iter().enumerate() {
        if let Some(pts) = mu.geometry.points() {
            if pts.iter().any(|p| !matches!(p.kind, PointKind::Fixed)) {
                continue;
            }
            let w = |p: &PathPoint| match p.frame {
                None => p.local,
                Some(k) => frames.origin[k] + frames.rot[k] * p.local,
            };
            for k in 1..pts.len() {
                if (w(&pts[k]) - w(&pts[k - 1])).norm() < 1e-9 {
                    return Err(cx.err(
                        format!("muscles[{i}].path[{k}]"),
                        format!("coincides with the previous point: muscle `{}` has a zero-length segment", mu.name),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A path wrap from the named object of body `body`.
pub(super) fn wrap_of(
    cx: &Ctx,
    tree: &Tree,
    body: usize,
    spec: &WrapObjectSpec,
    range: Option<(usize, usize)>,
) -> Result<crate::model::path::wrap::PathWrap> {
    use super::schema::WrapShapeSpec;
    use crate::model::path::wrap::{PathWrap, WrapShape};
    // Bodies are validated in file order, so the file index is the tree index.
    let b = &tree.bodies[body];
    let f = format!("bodies[{body}].wrap_objects[{}]", spec.name);
    let shape = match &spec.shape {
        WrapShapeSpec::Cylinder { radius, length } => WrapShape::Cylinder {
            radius: cx.positive(&format!("{f}.shape.radius"), *radius)?,
            length: cx.positive(&format!("{f}.shape.length"), *length)?,
        },
        WrapShapeSpec::Sphere { radius } => {
            WrapShape::Sphere { radius: cx.positive(&format!("{f}.shape.radius"), *radius)? }
        }
        WrapShapeSpec::Ellipsoid { dimensions } => {
            for (k, d) in dimensions.iter().enumerate() {
                cx.positive(&format!("{f}.shape.dimensions[{k}]"), *d)?;
            }
            WrapShape::Ellipsoid { radii: Vector3::from(*dimensions) }
        }
    };
    let rb = b.rotation.unwrap_or_else(Matrix3::identity);
    let t = cx.vec3(&format!("{f}.translation"), spec.translation)?;
    let r = body_fixed_xyz(cx.vec3(&format!("{f}.xyz_body_rotation"), spec.xyz_body_rotation)?);
    Ok(PathWrap {
        name: spec.name.clone(),
        shape,
        frame: Some(b.joint),
        rotation: rb * r,
        translation: b.origin + rb * t,
        quadrant: spec.quadrant,
        active: spec.active,
        range,
    })
}
