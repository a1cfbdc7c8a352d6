//! Wrapping obstacles of muscle paths (OpenSim's `WrapCylinder`, `WrapSphere`,
//! `WrapEllipsoid`): their data, validated and placed in joint frames.
//!
//! The path's pass over its obstacles (`apply_wraps`, [`super`]) inserts, for every obstacle a path segment wraps over, two tangent points
//! (fixed to the obstacle's frame at this configuration) and the length of the surface path
//! between them; the path kernel ([`super`]) then sums the straight segments and
//! the arcs and takes the moment arms from the straight segments only (envelope property).
//!
//! ## OpenSim's semantics (`GeometryPath::applyWrapObjects`, `Wrap*::wrapLine`)
//! * Every `PathWrap` of the path, in order, looks at the segments between the first and the
//!   last active point of its range (the whole path without a range); a segment between two
//!   tangent points of the same obstacle is skipped. A *mandatory* wrap (the straight
//!   segment penetrates the obstacle) is taken at once; otherwise, among the segments that
//!   *may* wrap (a one-sided obstacle whose allowed side the segment passes on the wrong side
//!   of), the one whose length grows least. A path with several obstacles repeats the pass
//!   (each obstacle against the tangent points of the others) until the length settles, as
//!   [`Wrapping`] says (OpenSim's own iteration, with its cached tangent positions, by
//!   default); after the first pass, if the first obstacle did not wrap and a point lay
//!   inside the second, the two swap order.
//! * No wrap when either end of the segment lies inside the obstacle (for a cylinder: closer
//!   to its axis than the radius).
//! * **Cylinder** (axis `z`, centred, `length` along `z`): unconstrained (`quadrant` `all`)
//!   it wraps only when the segment comes closer to the axis than `radius`; one-sided it also
//!   wraps around the allowed side when the segment passes on the other side or both ends
//!   lie on the other side. The tangent points sit on the planar tangents from the ends, at
//!   heights that [`Wrapping`] chooses: OpenSim 4.6's (by default; slid to a plane through
//!   both ends, then, on a path with other obstacles, moved until the segments meet the
//!   helix's first and last 2 mm chords within 0.1°, see [`Wrapping::Opensim`]), or the
//!   **exact geodesic**'s: with the ends' distances
//!   `ρ₁, ρ₂` from the axis, the planar tangent lengths `dᵢ = √(ρᵢ² − r²)`, the wrap angle
//!   `θ` about the axis and `s = d₁ + rθ + d₂`, the cylinder and the tangent planes unroll
//!   into one plane, so `L = √(s² + Δz²)` and the tangent points sit at heights
//!   `z₁ + Δz d₁/s` and `z₁ + Δz (d₁ + rθ)/s`. Between them the path is the helix,
//!   `√((rθ)² + (z₂ − z₁)²)` long. No wrap when both tangent points (OpenSim's slid ones) lie
//!   beyond the cylinder's ends.
//! * **Sphere**: it wraps only when the segment penetrates it; the path is the **great
//!   circle** in the plane of the two ends and the centre, `L = √(d₁² − r²) + rθ +
//!   √(d₂² − r²)`; a one-sided sphere may take the far side.
//! * **Ellipsoid**: it wraps only when the segment penetrates it. The path lies in OpenSim's
//!   wrapping plane through both ends and a surface point `c₁` chosen by its *hybrid*
//!   method (the closest surface point to where the segment crosses the coordinate plane of
//!   the axis it is most parallel to, blended with the mean direction of the closest points
//!   along the segment, the "fan"), flipped to the allowed side of a one-sided ellipsoid.
//!   [`Wrapping::Opensim`] then follows OpenSim 4.6 to round-off: its 298-sample fan, its
//!   damped Gauss–Newton tangent points and its distance over the surface as ≈1 mm chords;
//!   [`Wrapping::Exact`] takes a Gauss–Legendre fan, the exact tangents from each end to the
//!   plane's ellipse and that ellipse's arc. The plane moves with the segment's ends (its
//!   normal and point are functions of both), so the length is not stationary in the
//!   tangent points.
//! * **Moment arms** are OpenSim's (`computeMomentArm`): a unit tension along the straight
//!   segments, the tangent points fixed on their obstacle, no force along a segment whose
//!   ends share a body. For the cylinder's helix and the sphere's great circle (geodesics)
//!   that is `−∂L/∂q`; for the ellipsoid's plane section it is not (on arm26's BIClong the
//!   two differ by up to 6·10⁻³ m, in OpenSim as in sinew).
//!
//! Cylinder, sphere and ellipsoid are computed on the scalar type of the path (dual numbers
//! give the motion of the tangent points, so `dR/dt` is exact; the ellipsoid's closest-point
//! roots carry their implicit-function derivatives).

use crate::math::{Mat3, Scalar, Vec3};
use crate::model::rigid::Frames;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The side of an obstacle a path may wrap on (OpenSim's `quadrant`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Quadrant {
    /// Either side.
    #[default]
    #[serde(rename = "all")]
    All,
    /// `+x` side.
    #[serde(rename = "+x")]
    PosX,
    /// `−x` side.
    #[serde(rename = "-x")]
    NegX,
    /// `+y` side.
    #[serde(rename = "+y")]
    PosY,
    /// `−y` side.
    #[serde(rename = "-y")]
    NegY,
    /// `+z` side.
    #[serde(rename = "+z")]
    PosZ,
    /// `−z` side.
    #[serde(rename = "-z")]
    NegZ,
}

impl Quadrant {
    /// Parse OpenSim's spelling (`all`, `x`, `+x`, `-x`, …; `x` means `+x`).
    pub fn parse(s: &str) -> Option<Quadrant> {
        Some(match s.trim() {
            "all" => Quadrant::All,
            "x" | "+x" => Quadrant::PosX,
            "-x" => Quadrant::NegX,
            "y" | "+y" => Quadrant::PosY,
            "-y" => Quadrant::NegY,
            "z" | "+z" => Quadrant::PosZ,
            "-z" => Quadrant::NegZ,
            _ => return None,
        })
    }

    /// `(axis index, sign)` of a one-sided quadrant; `None` for `all`.
    pub fn side(self) -> Option<(usize, f64)> {
        match self {
            Quadrant::All => None,
            Quadrant::PosX => Some((0, 1.0)),
            Quadrant::NegX => Some((0, -1.0)),
            Quadrant::PosY => Some((1, 1.0)),
            Quadrant::NegY => Some((1, -1.0)),
            Quadrant::PosZ => Some((2, 1.0)),
            Quadrant::NegZ => Some((2, -1.0)),
        }
    }
}

/// The obstacle's shape, in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub enum WrapShape {
    /// Cylinder along its z axis (radius, length in m).
    Cylinder {
        /// m.
        radius: f64,
        /// m (centred on the origin).
        length: f64,
    },
    /// Sphere about the origin.
    Sphere {
        /// m.
        radius: f64,
    },
    /// Ellipsoid with semi-axes along x, y, z.
    Ellipsoid {
        /// m.
        radii: Vector3<f64>,
    },
}

/// One obstacle on a path, placed in a joint frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PathWrap {
    /// The wrap object's name.
    pub name: String,
    /// Shape.
    pub shape: WrapShape,
    /// Carrying joint frame (`None` = ground).
    pub frame: Option<usize>,
    /// Orientation of the obstacle frame in the joint frame.
    pub rotation: Matrix3<f64>,
    /// Obstacle origin in the joint frame (m).
    pub translation: Vector3<f64>,
    /// Allowed side.
    pub quadrant: Quadrant,
    /// Inactive obstacles are ignored.
    pub active: bool,
    /// Path-point index range `[first, last]` (0-based, inclusive) the wrap applies to;
    /// `None` = the whole path.
    pub range: Option<(usize, usize)>,
}

/// Which wrapping a path follows. A problem file names it in a muscle's `wrapping`
/// (default `opensim`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wrapping {
    /// OpenSim 4.6's, to reproduce its lengths and `computeMomentArm`:
    /// * a cylinder's tangent points at OpenSim's heights (`WrapCylinder::wrapLine`:
    ///   slid to the plane through both ends and an apex, then, on a path with other
    ///   obstacles, moved along the surface line until the segment meets the helix's first
    ///   2 mm chord within 0.1°), not the helix geodesic's (they differ by up to about
    ///   1e-4 m on arm26); a long cylinder wrap whose short way turns negatively about the
    ///   axis one full turn too far, as OpenSim 4.6 takes it (`_make_spiral_path`; mirror
    ///   images of one path then differ in length);
    /// * an ellipsoid's path as OpenSim computes it (its fan of 298 closest points, its
    ///   tangent-point iteration, its chords over the surface; `WrapEllipsoid::wrapLine`);
    /// * with two or more obstacles OpenSim's iteration (`GeometryPath::applyWrapObjects`): at
    ///   most [`OPENSIM_MAX_PASSES`] passes, until the length changes by less than
    ///   [`OPENSIM_TOLERANCE_M`]; a tangent point's position in the straight segments (their
    ///   lengths and force directions) is the one it had when OpenSim first measured it (the
    ///   end of the first pass in which it is on the path, or a length comparison before),
    ///   because OpenSim caches a wrap point's ground location and
    ///   `PathWrapPoint::setLocation` does not invalidate that cache. On arm26's TRIlong (two
    ///   obstacles) this path is up to 4.6 mm longer than the one its own tangent points
    ///   describe.
    #[default]
    Opensim,
    /// The cylinder's exact helix geodesic, and the fixed point of the multi-obstacle
    /// iteration (up to [`MAX_PASSES`] passes, until [`ITERATION_TOLERANCE_M`]) measured on
    /// the final tangent points.
    Exact,
}

/// OpenSim's passes over the obstacles of a path with two or more of them at most
/// (`GeometryPath::applyWrapObjects`, OpenSim 4.6).
pub const OPENSIM_MAX_PASSES: usize = 8;
/// OpenSim stops the passes when the length changes by less than this (m; same source).
pub const OPENSIM_TOLERANCE_M: f64 = 5e-4;
/// The multi-obstacle iteration of [`Wrapping::Exact`] stops when the length changes by
/// less than this (m).
pub const ITERATION_TOLERANCE_M: f64 = 1e-13;
/// Passes of [`Wrapping::Exact`] at most (it normally stops after a few).
pub const MAX_PASSES: usize = 200;

/// What one obstacle does with one straight segment (OpenSim's `WrapAction`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WrapAction {
    /// The segment passes the obstacle.
    #[default]
    NoWrap,
    /// An end of the segment lies inside the obstacle: no wrap.
    InsideRadius,
    /// The segment may wrap (one-sided obstacle); the segment whose length grows least wraps.
    Wrapped,
    /// The segment penetrates the obstacle and must wrap.
    Mandatory,
}

/// A wrap of one segment: tangent points (obstacle frame, m) and the surface length (m).
#[derive(Clone, Copy, Debug)]
pub struct Contact<T: Scalar> {
    /// Tangent point on the side of the segment's first end.
    pub r1: Vec3<T>,
    /// Tangent point on the side of the segment's second end.
    pub r2: Vec3<T>,
    /// Length of the path on the surface from `r1` to `r2` (m).
    pub arc: T,
}

fn sign(x: f64) -> f64 {
    if x >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

pub(super) fn re3<T: Scalar>(v: &Vec3<T>) -> Vector3<f64> {
    Vector3::new(v.x.re(), v.y.re(), v.z.re())
}

fn lift3<T: Scalar>(v: &Vector3<f64>) -> Vec3<T> {
    Vec3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z))
}

fn norm<T: Scalar>(v: &Vec3<T>) -> T {
    v.dot(v).sqrt()
}

/// The angle between two vectors, `atan2(|u × v|, u · v)` (rad, in [0, π]).
fn angle_between<T: Scalar>(u: &Vec3<T>, v: &Vec3<T>) -> T {
    norm(&u.cross(v)).atan2(u.dot(v))
}

impl PathWrap {
    /// The obstacle frame in world coordinates: `(R, o)` with `x_world = o + R x_obstacle`.
    pub(super) fn placement<T: Scalar>(&self, f: &Frames<T>) -> (Mat3<T>, Vec3<T>) {
        let rot = self.rotation.map(T::cst);
        let tr = lift3::<T>(&self.translation);
        match self.frame {
            None => (rot, tr),
            Some(fr) => (f.rot[fr] * rot, f.origin[fr] + f.rot[fr] * tr),
        }
    }

    /// What the obstacle does with the segment `p1 → p2` (obstacle frame, m), on a path whose
    /// only obstacle this is when `single`.
    pub(crate) fn wrap_line<T: Scalar>(
        &self,
        p1: &Vec3<T>,
        p2: &Vec3<T>,
        wrapping: Wrapping,
        single: bool,
    ) -> (WrapAction, Option<Contact<T>>) {
        let side = self.quadrant.side();
        match &self.shape {
            WrapShape::Cylinder { radius, length } => cylinder(*radius, *length, side, p1, p2, wrapping, single),
            WrapShape::Sphere { radius } => sphere(*radius, side, p1, p2),
            WrapShape::Ellipsoid { radii } => ellipsoid::wrap(radii, side, p1, p2, wrapping),
        }
    }
}

/// The two tangent points from `p` to the circle of radius `r` about the `z` axis in the
/// plane `z = p_z`: `(r²/ρ) v̂ ± (r/ρ)√(ρ² − r²) (ẑ × v̂)` with `v̂` the radial direction of
/// `p` and `ρ` its distance from the axis; `+` first (OpenSim's `r1a`).
fn circle_tangents<T: Scalar>(r: f64, p: &Vec3<T>) -> [Vec3<T>; 2] {
    let rho = (p.x * p.x + p.y * p.y).sqrt();
    let (vx, vy) = (p.x / rho, p.y / rho);
    let along = T::cst(r * r) / rho;
    let across = T::cst(r) / rho * (rho * rho - T::cst(r * r)).sqrt();
    let t = |s: f64| Vec3::new(vx * along - vy * across * T::cst(s), vy * along + vx * across * T::cst(s), p.z);
    [t(1.0), t(-1.0)]
}

/// Cylinder of `radius` and `length` (m) along `z` (see the module docs).
fn cylinder<T: Scalar>(
    radius: f64,
    length: f64,
    side: Option<(usize, f64)>,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
    wrapping: Wrapping,
    single: bool,
) -> (WrapAction, Option<Contact<T>>) {
    let r2 = radius * radius;
    let (a, b) = (re3(p1), re3(p2));
    if a.x * a.x + a.y * a.y < r2 || b.x * b.x + b.y * b.y < r2 {
        return (WrapAction::InsideRadius, None);
    }
    // Closest approach of the segment's line to the axis (the common perpendicular is
    // horizontal): t along p1 → p2 and its squared distance from the axis.
    let d = b - a;
    let dxy = d.x * d.x + d.y * d.y;
    let t12 = if dxy > 0.0 { -(a.x * d.x + a.y * d.y) / dxy } else { f64::NAN };
    let near = a + d * t12;
    let hits = near.x * near.x + near.y * near.y < r2 && t12 > 0.0 && t12 < 1.0;
    let mut action = WrapAction::Wrapped;
    match side {
        None => {
            if !hits {
                return (WrapAction::NoWrap, None);
            }
            action = WrapAction::Mandatory;
        }
        Some((k, s)) => {
            if sign(a[k]) == s || sign(b[k]) == s {
                if hits {
                    action = WrapAction::Mandatory;
                } else if !(sign(a[k]) != sign(b[k]) && sign(near[k]) != s) {
                    return (WrapAction::NoWrap, None);
                }
            }
        }
    }
    let c1 = circle_tangents(radius, p1);
    let c2 = circle_tangents(radius, p2);
    let (c1r, c2r) = (c1.map(|c| re3(&c)), c2.map(|c| re3(&c)));
    let radial = |v: &Vector3<f64>| Vector3::new(v.x, v.y, 0.0) / radius;
    let (u1, u2) = (c1r.map(|c| radial(&c)), c2r.map(|c| radial(&c)));
    // (index of r1, index of r2, long way round)
    // (index of r1, index of r2, long way round, OpenSim's far-side apex)
    let (i1, i2, long_wrap, far_apex) = match side {
        None => {
            let mut best = (0, 0, f64::NEG_INFINITY);
            for i in 0..2 {
                for j in 0..2 {
                    let dot = u1[i].dot(&u2[j]);
                    if dot > best.2 {
                        best = (i, j, dot);
                    }
                }
            }
            (best.0, best.1, false, false)
        }
        Some((k, s)) => {
            // OpenSim's choice of the tangent points on the active side (a = 0, b = 1).
            let on = |v: &Vector3<f64>| sign(v[k]) == s;
            let alpha = u1[0].dot(&u2[1]).clamp(-1.0, 1.0).acos();
            let beta = u1[1].dot(&u2[0]).clamp(-1.0, 1.0).acos();
            let (i1, i2) = if on(&c1r[0]) && on(&c1r[1]) {
                if on(&c2r[0]) {
                    (1, 0)
                } else {
                    (0, 1)
                }
            } else if on(&c1r[0]) {
                (0, 1)
            } else if on(&c1r[1]) || on(&c2r[0]) {
                (1, 0)
            } else if on(&c2r[1]) || alpha > beta {
                (0, 1)
            } else {
                (1, 0)
            };
            let none_on = ![&c1r[0], &c1r[1], &c2r[0], &c2r[1]].iter().any(|v| on(v));
            let far_apex = none_on || ((i1, i2) == (0, 1)) == (alpha > beta);
            let sum_musc = (c1r[i1] - a) + (c2r[i2] - b);
            let sum_r = radius * (u1[i1] + u2[i2]);
            (i1, i2, sum_r.dot(&sum_musc) < 0.0, far_apex)
        }
    };
    // OpenSim slides the planar tangent points (at their ends' heights) along the surface
    // lines, and the path touches the finite cylinder when one of them lies between its ends.
    let (t1, t2) = (c1[i1], c2[i2]);
    let (z1s, z2s) = opensim_slide(radius, p1, p2, &t1, &t2, far_apex);
    let half = 0.5 * length;
    let beyond = |z: T| !(-half..=half).contains(&z.re());
    if beyond(z1s) && beyond(z2s) {
        return (WrapAction::NoWrap, None);
    }
    let rr = T::cst(radius);
    let rad1 = Vec3::new(t1.x, t1.y, T::zero());
    let rad2 = Vec3::new(t2.x, t2.y, T::zero());
    // The turn from r₁ to r₂ the short way about +z (+1) or −z (−1), and the helix's angle
    // and sense of turn about +z. OpenSim 4.6 takes the long way as `2π − θ` of the signed
    // short angle `θ`, turning negatively: right when the short way turns positively, a full
    // turn too far (`2π + |θ|`) when it turns negatively (`WrapCylinder::_make_spiral_path`;
    // mirror images of one path then differ in length, tools/crosscheck/README.md).
    // `Wrapping::Opensim` follows it; `Wrapping::Exact` takes the long way itself.
    let theta0 = angle_between(&rad1, &rad2);
    let turn = if (rad1.x * rad2.y - rad1.y * rad2.x).re() >= 0.0 { 1.0 } else { -1.0 };
    let (theta, sense) = match (long_wrap, wrapping) {
        (false, _) => (theta0, turn),
        (true, Wrapping::Opensim) => (T::cst(2.0 * PI) - theta0 * T::cst(turn), -1.0),
        (true, Wrapping::Exact) => (T::cst(2.0 * PI) - theta0, -turn),
    };
    let arc_xy = rr * theta;
    let (z1, z2) = match wrapping {
        // OpenSim 4.6 leaves a path's only obstacle as slid (`WrapResult::singleWrap`, when
        // nothing is drawn, as in scripts and tools).
        Wrapping::Opensim if single => (z1s, z2s),
        Wrapping::Opensim => opensim_cylinder_heights(radius, p1, p2, &t1, &t2, (z1s, z2s), theta, sense),
        Wrapping::Exact => {
            // The exact geodesic: unrolled, the path is a straight line of horizontal extent s.
            let d1 = (p1.x * p1.x + p1.y * p1.y - T::cst(r2)).sqrt();
            let d2 = (p2.x * p2.x + p2.y * p2.y - T::cst(r2)).sqrt();
            let s = d1 + arc_xy + d2;
            let dz = p2.z - p1.z;
            (p1.z + dz * d1 / s, p1.z + dz * (d1 + arc_xy) / s)
        }
    };
    let dz = z2 - z1;
    let arc = (arc_xy * arc_xy + dz * dz).sqrt();
    (action, Some(Contact { r1: Vec3::new(t1.x, t1.y, z1), r2: Vec3::new(t2.x, t2.y, z2), arc }))
}

fn unit<T: Scalar>(v: Vec3<T>) -> Vec3<T> {
    let n = norm(&v);
    v / n
}

/// The heights OpenSim gives the planar tangent points `r₁`, `r₂` of a cylinder wrap first
/// (`WrapCylinder::wrapLine`): each slides along its surface line to the plane through both
/// ends and the "apex", the surface point above the axis point nearest
/// `m = p₁ + ρ₁/(ρ₁ + ρ₂) (p₂ − p₁)` on the wrap side (the far side for `far`), and keeps the
/// new height when its axis foot is nearer the other end's foot than its own end's foot is.
fn opensim_slide<T: Scalar>(radius: f64, p1: &Vec3<T>, p2: &Vec3<T>, r1: &Vec3<T>, r2: &Vec3<T>, far: bool) -> (T, T) {
    let rr = T::cst(radius);
    let (rho1, rho2) = ((p1.x * p1.x + p1.y * p1.y).sqrt(), (p2.x * p2.x + p2.y * p2.y).sqrt());
    let m = p1 + (p2 - p1) * (rho1 / (rho1 + rho2));
    let axis_pt = Vec3::new(T::zero(), T::zero(), m.z);
    let normal = unit(unit(p1 - axis_pt).cross(&unit(p2 - axis_pt)));
    let vert = unit(Vec3::new(-normal.y, normal.x, T::zero()));
    let (apex1, apex2) = (axis_pt + vert * rr, axis_pt - vert * rr);
    let near1 = re3(&(m - apex1)).norm_squared() < re3(&(m - apex2)).norm_squared();
    let apex = if near1 != far { apex1 } else { apex2 };
    let plane = unit(unit(p1 - apex).cross(&unit(p2 - apex)));
    let d = -p1.dot(&plane);
    let (f1, f2) = (p1.z, p2.z); // axis feet of the ends (heights)
    let slide = |r: &Vec3<T>, own: T, other: T| -> T {
        if plane.z.re().abs() < 1e-300 {
            return r.z;
        }
        let z = -(plane.x * r.x + plane.y * r.y + d) / plane.z;
        // OpenSim intersects the surface line only within ±10 m of the point.
        if (z - r.z).re().abs() > 10.0 {
            return r.z;
        }
        if (z - other).re().abs() < (own - other).re().abs() {
            z
        } else {
            r.z
        }
    };
    (slide(r1, f1, f2), slide(r2, f2, f1))
}

/// OpenSim's helix between tangent points is drawn in chords of this length (m;
/// `WrapCylinder::_make_spiral_path`).
const OPENSIM_SPIRAL_CHORD_M: f64 = 0.002;
/// OpenSim moves a cylinder tangent point until the segment to it and the helix's first
/// chord make angles with the axis within this of each other (rad; 0.1°, `WrapCylinder`).
const OPENSIM_TANGENCY_RAD: f64 = 0.1 * PI / 180.0;
/// At most this many of those moves (`WrapCylinder`'s `MAX_ITERATIONS`).
const OPENSIM_TANGENCY_ITERATIONS: usize = 100;
/// Each move goes this multiple of the way to the surface line's point nearest the line
/// from the end to the chord's far point (`WrapCylinder::_adjust_tangent_point`).
const OPENSIM_TANGENCY_OVERSHOOT: f64 = 1.5;

/// The heights of a cylinder wrap's tangent points as OpenSim 4.6 computes them
/// (`WrapCylinder::_make_spiral_path`), from the slid heights `z` ([`opensim_slide`]): the
/// helix from `r₁` to `r₂` (angle `θ` turned in the `sense` ±1 about `+z`) is cut into chords of
/// [`OPENSIM_SPIRAL_CHORD_M`]; while the segment `p₁ → r₁` and the first chord `r₁ → w₁`
/// make angles with the axis more than [`OPENSIM_TANGENCY_RAD`] apart, `r₁` moves along its
/// surface line [`OPENSIM_TANGENCY_OVERSHOOT`] times the way to the line's point nearest
/// the line `p₁ w₁` (and `r₂` likewise, against the last chord `w₂ → r₂`), at most
/// [`OPENSIM_TANGENCY_ITERATIONS`] times. OpenSim 4.6 places `w₂` by turning the current
/// `r₁` (already moved in this step) about the axis and raising it by the helix's axial
/// extent from the start of the step; sinew does the same, which decides where the moves
/// settle (on arm26's TRIlong, whose 3 mm TRIlongglen cylinder takes about 100 moves: up
/// to 1.3e-4 m in tangent points and 6e-5 m in length otherwise). A helix shorter than
/// two chords is left as slid.
/// Computed on the path's scalar type (the decisions on the real parts).
#[allow(clippy::too_many_arguments)]
fn opensim_cylinder_heights<T: Scalar>(
    radius: f64,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
    t1: &Vec3<T>,
    t2: &Vec3<T>,
    z: (T, T),
    theta: T,
    sense: f64,
) -> (T, T) {
    let rr = T::cst(radius);
    let (mut z1, mut z2) = z;
    let (ux, uy) = (t1.x / rr, t1.y / rr);
    let adjust = |p: &Vec3<T>, r: &Vec3<T>, w: &Vec3<T>| -> Option<T> {
        let (pr, rw) = (unit(r - p), unit(w - r));
        if (pr.z.acos() - rw.z.acos()).re().abs() <= OPENSIM_TANGENCY_RAD {
            return None;
        }
        // The surface line's point nearest the line p → w (closest points of two lines).
        let da = w - p;
        let w0 = p - Vec3::new(r.x, r.y, T::zero());
        let (a, b, dd, e) = (da.dot(&da), da.z, da.dot(&w0), w0.z);
        let height = (a * e - b * dd) / (a - b * b);
        Some(r.z + (height - r.z) * T::cst(OPENSIM_TANGENCY_OVERSHOOT))
    };
    // The chords' far points turn by fixed angles while their number stays the same.
    let mut turns: Option<(f64, [(T, T); 2])> = None;
    for _ in 0..OPENSIM_TANGENCY_ITERATIONS {
        let dz = z2 - z1;
        let length = ((rr * theta) * (rr * theta) + dz * dz).sqrt();
        let chords = (length.re() / OPENSIM_SPIRAL_CHORD_M).floor().max(1.0);
        if chords < 2.0 {
            break;
        }
        let ts = [1.0 / chords, 1.0 - 1.0 / chords];
        let [(c1, s1), (c2, s2)] = match turns {
            Some((n, cs)) if n == chords => cs,
            _ => {
                let turn = |t: f64| {
                    let phi = theta * T::cst(sense * t);
                    (phi.cos(), phi.sin())
                };
                let cs = [turn(ts[0]), turn(ts[1])];
                turns = Some((chords, cs));
                cs
            }
        };
        // A point of the helix from the height `from` of r₁ (OpenSim 4.6 turns r₁ itself
        // about the axis, so the far chord's point follows an r₁ just moved).
        let point = |(c, s): (T, T), t: f64, from: T| {
            Vec3::new(rr * (ux * c - uy * s), rr * (ux * s + uy * c), from + dz * T::cst(t))
        };
        let a1 = adjust(p1, &Vec3::new(t1.x, t1.y, z1), &point((c1, s1), ts[0], z1));
        let moved1 = a1.unwrap_or(z1);
        let a2 = adjust(p2, &Vec3::new(t2.x, t2.y, z2), &point((c2, s2), ts[1], moved1));
        if a1.is_none() && a2.is_none() {
            break;
        }
        z1 = moved1;
        z2 = a2.unwrap_or(z2);
    }
    (z1, z2)
}

/// The two tangent points from `p` to the sphere of radius `r` in the plane of unit normal
/// `n` through the centre: `(r²/d²) p ± (r/d²)√(d² − r²) (n × p)`, `d = |p|`.
fn sphere_tangents<T: Scalar>(r: f64, n: &Vec3<T>, p: &Vec3<T>) -> [Vec3<T>; 2] {
    let d2 = p.dot(p);
    let along = T::cst(r * r) / d2;
    let across = T::cst(r) / d2 * (d2 - T::cst(r * r)).sqrt();
    let np = n.cross(p);
    [p * along + np * across, p * along - np * across]
}

/// Sphere of `radius` (m) about the origin (see the module docs).
fn sphere<T: Scalar>(
    radius: f64,
    side: Option<(usize, f64)>,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
) -> (WrapAction, Option<Contact<T>>) {
    let (a, b) = (re3(p1), re3(p2));
    if a.norm() < radius || b.norm() < radius {
        return (WrapAction::InsideRadius, None);
    }
    // Intersections p2 + l (p1 − p2), both needed strictly inside the segment.
    let ri = a - b;
    let qa = ri.dot(&ri);
    let qb = 2.0 * b.dot(&ri);
    let qc = b.dot(&b) - radius * radius;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return (WrapAction::NoWrap, None);
    }
    let l1 = (-qb + disc.sqrt()) / (2.0 * qa);
    let l2 = (-qb - disc.sqrt()) / (2.0 * qa);
    if !(0.0 < l1 && l1 < 1.0 && 0.0 < l2 && l2 < 1.0) {
        return (WrapAction::NoWrap, None);
    }
    // The plane of p1, p2 and the centre (any plane through the line if they are collinear).
    let mut n = (p1 - p2).cross(p2);
    if re3(&n).norm() < 1e-5 * ri.norm() * b.norm() {
        let e = ri.normalize();
        let k = if e.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        n = lift3(&e.cross(&k));
    }
    let n = n / norm(&n);
    let c1 = sphere_tangents(radius, &n, p1);
    let c2 = sphere_tangents(radius, &n, p2);
    let (c1r, c2r) = (c1.map(|c| re3(&c) / radius), c2.map(|c| re3(&c) / radius));
    let mut best = (0, 0, f64::NEG_INFINITY);
    for i in 0..2 {
        for j in 0..2 {
            let dot = c1r[i].dot(&c2r[j]);
            if dot > best.2 {
                best = (i, j, dot);
            }
        }
    }
    let (mut i1, mut i2) = (best.0, best.1);
    let mut far = false;
    let mut action = WrapAction::Wrapped;
    if let Some((k, s)) = side {
        if sign(a[k]) == s || sign(b[k]) == s {
            // The segment penetrates the sphere (checked above).
            action = WrapAction::Mandatory;
        }
        if sign(a[k]) != s || sign(b[k]) != s {
            let sum_musc = (-a - b).normalize();
            i1 = if c1r[0].dot(&sum_musc) > c1r[1].dot(&sum_musc) { 0 } else { 1 };
            i2 = if c2r[0].dot(&sum_musc) > c2r[1].dot(&sum_musc) { 0 } else { 1 };
            let toward = (c1r[i1] * radius - a) + (c2r[i2] * radius - b);
            if toward[k] * s < 0.0 {
                i1 = 1 - i1;
                i2 = 1 - i2;
            }
            let sum_musc = (c1r[i1] * radius - a) + (c2r[i2] * radius - b);
            let sum_r = (c1r[i1] + c2r[i2]) * radius;
            far = sum_r.dot(&sum_musc) < 0.0;
        }
    }
    let (t1, t2) = (c1[i1], c2[i2]);
    let mut theta = angle_between(&t1, &t2);
    if far {
        theta = T::cst(2.0 * PI) - theta;
    }
    (action, Some(Contact { r1: t1, r2: t2, arc: T::cst(radius) * theta }))
}

mod ellipsoid;
