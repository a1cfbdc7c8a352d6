//! Wrapping over an ellipsoid the way OpenSim 4.6 does it (`WrapEllipsoid::wrapLine`,
//! method `hybrid`), on real numbers, in the ellipsoid's frame.
//!
//! The computation runs in coordinates scaled by `k = 3/(a + b + c)` (semi-axes `a, b, c`),
//! as OpenSim's does, so that its absolute tolerances mean the same here:
//! 1. no wrap if an end lies inside (`Σ(xᵢ/aᵢ)² − 1 < −10⁻⁴`), if the ends are seen from the
//!    centre in the same direction, or unless the segment crosses the surface twice;
//! 2. the *wrapping plane* through both ends and a surface point `c₁`: for the axis `i` the
//!    segment is most parallel to (`μ = |ê_i · p̂₁p₂|`), Frans' point (the closest surface point
//!    to where the segment crosses `xᵢ = 0`) when `μ ≥ 0.9`, the "fan" (the mean direction
//!    from 298 points along the chord to their closest surface points) when `μ ≤ 0.7073`,
//!    a blend in between (faded out near the chord's ends); a one-sided ellipsoid mirrors
//!    `c₁` to its allowed side (and pulls it toward the dividing plane by the fan weight);
//! 3. the tangent point from each end to the plane's ellipse, from the mirrored `c₁`;
//! 4. the distance over the surface between them, the short way, or the far way when a
//!    one-sided wrap would otherwise double back.
//!
//! Closest points follow Eberly's Newton iteration (Graphics Gems IV) as OpenSim runs it
//! (its start, its stop at `|f(t)| < 10⁻⁹`, its special cases for points on a coordinate
//! plane), on the real parts; on dual numbers the root carries the implicit-function
//! derivative `−(∂f/∂u)/f′` and keeps OpenSim's value. How steps 2–4 are evaluated is the
//! [`Method`]: OpenSim's own (its 298 fan samples, its damped Gauss–Newton tangent iteration
//! [`opensim_tangent`] and its chords [`chord_sum`]: OpenSim's lengths and moment arms to
//! round-off on arm26, tools/crosscheck/README.md), or the exact one
//! (a Gauss–Legendre fan of 32 closest points, [`FAN`], the closed-form tangents of the
//! plane ellipse and its arc by Gauss–Legendre quadrature: smooth in the configuration
//! except where OpenSim's discrete choices switch, within a few µm of OpenSim's on most
//! segments). Under both, the rates (dual parts) are those of the exact tangent points.

use super::{sign, WrapAction, Wrapping};
use crate::math::{Scalar, Vec3};
use nalgebra::{Matrix2, Vector2, Vector3};
use std::f64::consts::PI;

type V3 = Vector3<f64>;

/// An end inside the ellipsoid by more than this (of `Σ(xᵢ/aᵢ)² − 1`) aborts the wrap.
const INSIDE_TOLERANCE: f64 = 1e-4;
/// Ends within this (of `1 − cos` of the angle between them, seen from the centre) abort.
const COLLINEAR_TOLERANCE: f64 = 1e-4;
/// An end this close to the surface (of `Σ(xᵢ/aᵢ)² − 1`) is its own tangent point.
const ON_SURFACE_TOLERANCE: f64 = 1e-4;
/// Below this `μ` only the fan decides the plane (OpenSim `MU_BLEND_MIN`).
const MU_BLEND_MIN: f64 = 0.7073;
/// Above this `μ` only Frans' point decides the plane (OpenSim `MU_BLEND_MAX`).
const MU_BLEND_MAX: f64 = 0.9;
/// Samples of the fan along the chord (OpenSim `NUM_FAN_SAMPLES`).
const FAN_SAMPLES: usize = 300;
/// Frans' point fades out within this fraction of the chord's ends (`SV_BOUNDARY_BLEND`).
const BOUNDARY_BLEND: f64 = 0.3;
/// A coordinate this close to zero puts a point on a coordinate plane (`ROUNDOFF_ERROR`).
const ROUNDOFF: f64 = 2e-13;
/// Newton's iteration for closest points stops below this residual, or after 64 steps.
const NEWTON_TOLERANCE: f64 = 1e-9;
const NEWTON_STEPS: usize = 64;
/// OpenSim's chord length on the surface (m), which decides where it tests for a
/// wrong-way wrap.
const SEGMENT_M: f64 = 0.001;
/// OpenSim's largest number of chords on the surface.
const MAX_SEGMENTS: usize = 499;

/// OpenSim's wrapping plane for one segment, in the scaled coordinates: its unit normal,
/// the point the tangent searches start from (`c₁`, mirrored to the allowed side) and
/// whether the arc OpenSim takes is the long way round (more than half a turn of the plane
/// ellipse's parameter).
pub(super) struct Seed {
    pub factor: f64,
    pub normal: V3,
    pub start: V3,
    pub long: bool,
    /// OpenSim's far-side flag (the arc swept the other way round from `a₀`).
    pub far: bool,
    /// The tangent points from `p1` and `p2` (scaled coordinates).
    pub tangents: [V3; 2],
}

/// How a wrap over an ellipsoid is computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Method {
    /// The fan's mean direction along the chord.
    pub fan: FanRule,
    /// OpenSim's own tangent points (its damped Gauss–Newton iteration, [`opensim_tangent`])
    /// and distance (its chords, [`chord_sum`]) instead of the exact tangent points of the
    /// plane's ellipse and its arc length.
    pub opensim: bool,
}

impl Method {
    /// [`Wrapping::Opensim`]: OpenSim 4.6's path to round-off (its 298-sample fan, tangent
    /// iteration and chords); [`Wrapping::Exact`]: the same plane from a smooth fan rule,
    /// with the exact tangent points and arc in it (smooth in the configuration except
    /// where OpenSim's discrete choices switch).
    pub fn of(wrapping: Wrapping) -> Method {
        match wrapping {
            Wrapping::Opensim => Method { fan: FanRule::OpenSim, opensim: true },
            Wrapping::Exact => Method { fan: FAN, opensim: false },
        }
    }
}

/// `|x|` on any scalar type (by the sign of the real part).
fn abs_t<T: Scalar>(x: T) -> T {
    if x.re() < 0.0 {
        -x
    } else {
        x
    }
}

fn nrm<T: Scalar>(v: &Vec3<T>) -> T {
    v.dot(v).sqrt()
}

fn unit<T: Scalar>(v: &Vec3<T>) -> Vec3<T> {
    v / nrm(v)
}

/// `v/|v|`, or zero for a zero vector (OpenSim's `NormalizeOrZero`).
fn unit_or_zero<T: Scalar>(v: &Vec3<T>) -> Vec3<T> {
    let n = v.dot(v);
    if n.re() == 0.0 {
        Vec3::zeros()
    } else {
        v / n.sqrt()
    }
}

fn re3<T: Scalar>(v: &Vec3<T>) -> V3 {
    V3::new(v.x.re(), v.y.re(), v.z.re())
}

fn lift<T: Scalar>(v: &V3) -> Vec3<T> {
    Vec3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z))
}

/// The closest point on the ellipse `(x/a)² + (y/b)² = 1` to `(u, v)` (Eberly; OpenSim's
/// handling of points on the axes). The root `t` of Eberly's quartic
/// `f(t) = (t + a²)²(t + b²)² − a²u²(t + b²)² − b²v²(t + a²)² = 0` is found by Newton on the
/// real parts until `|f| <` [`NEWTON_TOLERANCE`] (OpenSim's stop, its value kept); on the
/// scalar type it gets the first derivative `−(∂f/∂(u, v))/f′` (implicit-function theorem).
fn closest_on_ellipse<T: Scalar>(a: f64, b: f64, u: T, v: T) -> (T, T) {
    let (a2, b2) = (a * a, b * b);
    let (ur, vr) = (u.re(), v.re());
    let near_x = ur.abs() <= ROUNDOFF;
    let near_y = vr.abs() <= ROUNDOFF;
    if near_x && near_y {
        return if a < b {
            (T::cst(if ur < 0.0 { -a } else { a }), v)
        } else {
            (u, T::cst(if vr < 0.0 { -b } else { b }))
        };
    }
    if near_x {
        if a >= b || vr.abs() >= b - a2 / b {
            return (u, T::cst(if vr >= 0.0 { b } else { -b }));
        }
        let y = v * T::cst(b2 / (b2 - a2));
        let ydb = y / T::cst(b);
        return (T::cst(a) * abs_t(T::one() - ydb * ydb).sqrt(), y);
    }
    if near_y {
        if b >= a || ur.abs() >= a - b2 / a {
            return (T::cst(if ur >= 0.0 { a } else { -a }), v);
        }
        let x = u * T::cst(a2 / (a2 - b2));
        let xda = x / T::cst(a);
        return (x, T::cst(b) * abs_t(T::one() - xda * xda).sqrt());
    }
    let (a2u2, b2v2) = (a2 * ur * ur, b2 * vr * vr);
    let mut t = if (ur / a).powi(2) + (vr / b).powi(2) < 1.0 { 0.0 } else { a.max(b) * ur.hypot(vr) };
    for _ in 0..NEWTON_STEPS {
        let (p, q) = (t + a2, t + b2);
        let f = p * p * q * q - a2u2 * q * q - b2v2 * p * p;
        if f.abs() < NEWTON_TOLERANCE {
            break;
        }
        let fp = 2.0 * (p * q * (p + q) - a2u2 * q - b2v2 * p);
        t -= f / fp;
    }
    let (p, q) = (t + a2, t + b2);
    let fp = 2.0 * (p * q * (p + q) - a2u2 * q - b2v2 * p);
    let f = T::cst(p * p * q * q) - u * u * T::cst(a2 * q * q) - v * v * T::cst(b2 * p * p);
    // The root's rate by the implicit-function theorem; its value stays OpenSim's.
    let tt = T::cst(t) - (f - T::cst(f.re())) / T::cst(fp);
    (u * T::cst(a2) / (tt + T::cst(a2)), v * T::cst(b2) / (tt + T::cst(b2)))
}

/// The closest point on the ellipsoid of semi-axes `a` to `u` (Eberly, OpenSim's iteration
/// and derivative as in [`closest_on_ellipse`]); a point on a coordinate plane (or `special`
/// given) reduces to that plane's ellipse.
fn closest_point<T: Scalar>(a: &V3, u: &Vec3<T>, special: Option<usize>) -> Vec3<T> {
    closest_point_from(a, u, special, &mut None)
}

/// [`closest_point`] with Newton's iteration on the ellipsoid's root `t` started from
/// `guess` when given, which then holds this point's root. Given the root the same point
/// found before (on the real parts), the iteration stops at once with the same root: the
/// dual-number pass of a wrap reuses the real pass's roots this way ([`FanRoots`]).
fn closest_point_from<T: Scalar>(a: &V3, u: &Vec3<T>, special: Option<usize>, guess: &mut Option<f64>) -> Vec3<T> {
    let ur = re3(u);
    match special.or_else(|| coordinate_plane(a, &ur)) {
        Some(0) => {
            let (y, z) = closest_on_ellipse(a.y, a.z, u.y, u.z);
            Vec3::new(u.x, y, z)
        }
        Some(1) => {
            let (z, x) = closest_on_ellipse(a.z, a.x, u.z, u.x);
            Vec3::new(x, u.y, z)
        }
        Some(_) => {
            let (x, y) = closest_on_ellipse(a.x, a.y, u.x, u.y);
            Vec3::new(x, y, u.z)
        }
        None => {
            let root = RootProblem::of(a, &ur);
            let mut t = [guess.unwrap_or(root.cold)];
            newton_roots(&root.a2, &[root.c], &mut t, [true]);
            *guess = Some(t[0]);
            root.point(u, t[0])
        }
    }
}

/// The coordinate plane whose ellipse [`closest_point_from`] reduces the closest point to
/// `u` (real parts) to: among the coordinates within [`ROUNDOFF`] of zero, the one whose
/// plane's ellipse has the smallest sum of semi-axes (OpenSim's choice); `None` off every
/// coordinate plane.
fn coordinate_plane(a: &V3, u: &V3) -> Option<usize> {
    let mut best = None;
    let mut min_sum = f64::INFINITY;
    for i in 0..3 {
        if u[i].abs() <= ROUNDOFF {
            let s = a.sum() - a[i];
            if min_sum > s {
                best = Some(i);
                min_sum = s;
            }
        }
    }
    best
}

/// Eberly's root problem of the closest point on the ellipsoid of semi-axes `a` to a point
/// `u` off the coordinate planes: the largest root `t` of
/// `f(t) = p²q²r² − c_x q²r² − c_y p²r² − c_z p²q²` with `p, q, r = t + a_x², t + a_y², t + a_z²`
/// and `c = a² ∘ u²`.
#[derive(Clone, Copy)]
struct RootProblem {
    a2: V3,
    c: V3,
    /// OpenSim's start: 0 inside the ellipsoid, `max(a)·|u|` outside.
    cold: f64,
}

impl RootProblem {
    fn of(a: &V3, u: &V3) -> RootProblem {
        let a2 = a.component_mul(a);
        let c = a2.component_mul(&u.component_mul(u));
        let cold = if u.component_div(a).norm_squared() < 1.0 { 0.0 } else { a.max() * u.norm() };
        RootProblem { a2, c, cold }
    }

    /// `(f(t), f′(t))`.
    fn poly(&self, t: f64) -> (f64, f64) {
        poly(&self.a2, self.c.x, self.c.y, self.c.z, t)
    }

    /// The closest point `u_i a_i² / (t + a_i²)` for the root `t` of `u`'s real parts, on
    /// `u`'s scalar type: the root's rate by the implicit-function theorem, its value kept.
    fn point<T: Scalar>(&self, u: &Vec3<T>, t: f64) -> Vec3<T> {
        let a2 = &self.a2;
        let (_, fp) = self.poly(t);
        let (p, q, r) = (t + a2.x, t + a2.y, t + a2.z);
        let f = T::cst((p * q * r).powi(2))
            - u.x * u.x * T::cst(a2.x * (q * r).powi(2))
            - u.y * u.y * T::cst(a2.y * (p * r).powi(2))
            - u.z * u.z * T::cst(a2.z * (p * q).powi(2));
        let tt = T::cst(t) - (f - T::cst(f.re())) / T::cst(fp);
        Vec3::new(
            u.x * T::cst(a2.x) / (tt + T::cst(a2.x)),
            u.y * T::cst(a2.y) / (tt + T::cst(a2.y)),
            u.z * T::cst(a2.z) / (tt + T::cst(a2.z)),
        )
    }
}

/// Eberly's `(f(t), f′(t))` for squared semi-axes `a2` and `c = a² ∘ u²` (see
/// [`RootProblem`]).
#[inline(always)]
fn poly(a2: &V3, cx: f64, cy: f64, cz: f64, t: f64) -> (f64, f64) {
    let (p, q, r) = (t + a2.x, t + a2.y, t + a2.z);
    let f = (p * q * r).powi(2) - cx * (q * r).powi(2) - cy * (p * r).powi(2) - cz * (p * q).powi(2);
    let (pq, pr, qr) = (p * q, p * r, q * r);
    let fp = 2.0 * (pq * r * (qr + pr + pq) - cx * qr * (q + r) - cy * pr * (p + r) - cz * pq * (p + q));
    (f, fp)
}

/// Newton's iteration `t ← t − f/f′` on several root problems of one ellipsoid (squared
/// semi-axes `a2`, the problems' `c` as in [`RootProblem`]) side by side, each from its
/// `t` and stopped as OpenSim stops it (`|f| <` [`NEWTON_TOLERANCE`], at most
/// [`NEWTON_STEPS`] steps): a problem that has stopped is held while the others go on, so
/// each `t` ends exactly where its own iteration alone would. Problems with `live` false
/// are left as they are. The lanes are laid out as arrays (one per coordinate) and every
/// step evaluates all of them, then keeps the live lanes' updates: the same operations per
/// lane in the same order, which the compiler runs as vector instructions.
fn newton_roots<const N: usize>(a2: &V3, c: &[V3; N], t: &mut [f64; N], mut live: [bool; N]) {
    let (cx, cy, cz) = (c.map(|c| c.x), c.map(|c| c.y), c.map(|c| c.z));
    for _ in 0..NEWTON_STEPS {
        let mut f = [0.0; N];
        let mut fp = [0.0; N];
        for k in 0..N {
            (f[k], fp[k]) = poly(a2, cx[k], cy[k], cz[k], t[k]);
        }
        let mut any = false;
        for k in 0..N {
            // OpenSim's stop; a NaN `f` does not stop (as in OpenSim).
            let stop = f[k].abs() < NEWTON_TOLERANCE;
            live[k] &= !stop;
            let step = t[k] - f[k] / fp[k];
            t[k] = if live[k] { step } else { t[k] };
            any |= live[k];
        }
        if !any {
            break;
        }
    }
}

/// Root problems solved side by side in the fan ([`newton_roots`]).
const FAN_LANES: usize = 8;

/// How the fan's mean direction along the chord is evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum FanRule {
    /// OpenSim's sum over the samples `i/300`, `i = 1 … 298` (the reference the module
    /// tests measure [`FAN`] against).
    OpenSim,
    /// The same mean as an integral over `[1/600, 597/600]` of the chord (the interval
    /// whose midpoint rule is OpenSim's sum), by Gauss–Legendre quadrature on this many
    /// equal panels of 4 nodes.
    Gauss(usize),
}

/// The roots of the fan's closest-point solves (Eberly's `t`, `None` until solved), kept
/// from the real pass of a wrap for its dual-number pass, which then needs no iteration.
pub(super) struct FanRoots([Option<f64>; FAN_SAMPLES]);

impl FanRoots {
    pub fn new() -> FanRoots {
        FanRoots([None; FAN_SAMPLES])
    }
}

/// 4-point Gauss–Legendre on [−1, 1]: nodes ±X4, weights W4.
const X4: [f64; 2] = [0.339_981_043_584_856_3, 0.861_136_311_594_052_6];
const W4: [f64; 2] = [0.652_145_154_862_546_1, 0.347_854_845_137_453_9];

/// The fan rule the path uses (see [`FanRule`] and the measured agreement in the module
/// tests).
pub(super) const FAN: FanRule = FanRule::Gauss(4);

/// OpenSim's wrapping plane for the segment `p1 → p2` (scaled ellipsoid frame, semi-axes
/// `a`), on any scalar type (see the module docs, step 2): its unit normal `n`, and the point
/// `c₁` before and after the pull toward a one-sided ellipsoid's dividing plane (the plane
/// passes through `p1`, `p2` and the second; the first, real, picks the tangent points).
/// `Err` is OpenSim's reason not to wrap.
pub(super) fn plane<T: Scalar>(
    a: &V3,
    side: Option<(usize, f64)>,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
    fan: FanRule,
    roots: &mut FanRoots,
) -> Result<(Vec3<T>, Vec3<T>, V3), WrapAction> {
    let (p1r, p2r) = (re3(p1), re3(p2));
    let p1e = p1r.component_div(a).norm_squared() - 1.0;
    let p2e = p2r.component_div(a).norm_squared() - 1.0;
    if p1e < -INSIDE_TOLERANCE || p2e < -INSIDE_TOLERANCE {
        return Err(WrapAction::InsideRadius);
    }
    if (p1r.normalize().dot(&p2r.normalize()) - 1.0).abs() < COLLINEAR_TOLERANCE {
        return Err(WrapAction::NoWrap);
    }
    let p1p2 = p1 - p2;
    // Crossings p2 + l (p1 − p2) of the surface, both strictly inside the segment.
    let inv2 = lift::<T>(&a.map(|x| 1.0 / (x * x)));
    let (aa, bb, cc) = (
        p1p2.component_mul(&p1p2).dot(&inv2),
        T::cst(2.0) * p1p2.component_mul(p2).dot(&inv2),
        p2.component_mul(p2).dot(&inv2) - T::one(),
    );
    let disc = bb * bb - T::cst(4.0) * aa * cc;
    if disc.re() < 0.0 {
        return Err(WrapAction::NoWrap);
    }
    let l1 = (-bb + disc.sqrt()) / (T::cst(2.0) * aa);
    let l2 = (-bb - disc.sqrt()) / (T::cst(2.0) * aa);
    let inside = |l: T| 0.0 < l.re() && l.re() < 1.0;
    if !(inside(l1) && inside(l2)) {
        return Err(WrapAction::NoWrap);
    }
    let r1 = p2 + p1p2 * l1;
    let r2 = p2 + p1p2 * l2;
    let r1r2 = r2 - r1;

    // The wrapping plane's surface point c1 (hybrid method).
    let e = unit(&p1p2);
    let mut mu = Vec3::new(abs_t(e.x), abs_t(e.y), abs_t(e.z));
    let mut best = 0;
    for i in 1..3 {
        if mu[i].re() > mu[best].re() {
            best = i;
        }
    }
    let tb = -r1[best] / r1r2[best];
    let frans = closest_point(a, &(r1 + r1r2 * tb), Some(best));
    if mu[best].re() > MU_BLEND_MIN {
        let tr = tb.re();
        let s = if !(0.0..=1.0).contains(&tr) {
            T::zero()
        } else if tr < BOUNDARY_BLEND {
            tb / T::cst(BOUNDARY_BLEND)
        } else if tr > 1.0 - BOUNDARY_BLEND {
            (T::one() - tb) / T::cst(BOUNDARY_BLEND)
        } else {
            T::one()
        };
        if s.re() < 1.0 {
            mu[best] = T::cst(MU_BLEND_MIN) + s * (mu[best] - T::cst(MU_BLEND_MIN));
        }
    }
    let mub = mu[best];
    let mut c1 = if mub.re() > MU_BLEND_MIN { frans } else { Vec3::zeros() };
    // OpenSim starts the fan weight at −∞ (`None`) and leaves it there for Frans' point
    // alone (its "unset" test compares −∞ with −∞ by difference, which is never true).
    let mut fan_weight: Option<T> = None;
    if mub.re() < MU_BLEND_MAX {
        let mid = r1 + r1r2 * T::cst(0.5);
        // The samples (chord parameter, weight), in the order of OpenSim's sum.
        let mut samples = [(0.0, 0.0); FAN_SAMPLES];
        let mut count = 0;
        match fan {
            FanRule::OpenSim => {
                for i in 1..FAN_SAMPLES - 1 {
                    samples[count] = (i as f64 / FAN_SAMPLES as f64, 1.0);
                    count += 1;
                }
            }
            FanRule::Gauss(panels) => {
                let (lo, hi) = (0.5 / FAN_SAMPLES as f64, (FAN_SAMPLES as f64 - 1.5) / FAN_SAMPLES as f64);
                let h = (hi - lo) / panels as f64;
                for k in 0..panels {
                    let m = lo + h * (k as f64 + 0.5);
                    for (x, w) in X4.iter().zip(W4) {
                        for s in [m - 0.5 * h * x, m + 0.5 * h * x] {
                            // FAN's 4 panels give 32 samples; the roots hold FAN_SAMPLES.
                            debug_assert!(count < FAN_SAMPLES, "Gauss({panels}) has more samples than FanRoots");
                            if count < FAN_SAMPLES {
                                samples[count] = (s, w);
                                count += 1;
                            }
                        }
                    }
                }
            }
        }
        // Each sample's closest point as closest_point_from finds it; the roots of the
        // samples off the coordinate planes FAN_LANES at a time.
        let mut v_sum = Vec3::<T>::zeros();
        let a2 = a.component_mul(a);
        for k0 in (0..count).step_by(FAN_LANES) {
            let lanes = FAN_LANES.min(count - k0);
            let mut sv = [Vec3::<T>::zeros(); FAN_LANES];
            let mut problems = [RootProblem { a2: V3::zeros(), c: V3::zeros(), cold: 0.0 }; FAN_LANES];
            let mut t = [0.0; FAN_LANES];
            let mut live = [false; FAN_LANES];
            for l in 0..lanes {
                sv[l] = r1 + r1r2 * T::cst(samples[k0 + l].0);
                let ur = re3(&sv[l]);
                if coordinate_plane(a, &ur).is_none() {
                    problems[l] = RootProblem::of(a, &ur);
                    t[l] = roots.0[k0 + l].unwrap_or(problems[l].cold);
                    live[l] = true;
                }
            }
            let solved = live;
            newton_roots(&a2, &problems.map(|p| p.c), &mut t, live);
            for l in 0..lanes {
                let c = if solved[l] {
                    roots.0[k0 + l] = Some(t[l]);
                    problems[l].point(&sv[l], t[l])
                } else {
                    closest_point_from(a, &sv[l], None, &mut roots.0[k0 + l])
                };
                v_sum += unit(&(c - sv[l])) * T::cst(samples[k0 + l].1);
            }
        }
        let toward = mid + unit(&v_sum);
        let fan_point = closest_point(a, &toward, None);
        if mub.re() <= MU_BLEND_MIN {
            c1 = fan_point;
            fan_weight = Some(T::one());
        } else {
            let tt = (mub - T::cst(MU_BLEND_MIN)) / T::cst(MU_BLEND_MAX - MU_BLEND_MIN);
            c1 = closest_point(a, &(c1 * tt + fan_point * (T::one() - tt)), None);
            fan_weight = Some(T::one() - tt);
        }
    }
    let mut start = re3(&c1);
    if let Some((k, s)) = side {
        if sign(c1[k].re()) != s {
            c1[k] = -c1[k];
            start = re3(&c1);
            if let Some(fw) = fan_weight {
                let fw = if fw.re() > 1.0 { T::one() } else { fw };
                if fw.re() > 0.0 {
                    // The pull toward the bisection of c1 and its mirror image, c1[k] = 0.
                    c1[k] *= T::one() - fw;
                    c1 = closest_point(a, &c1, None);
                }
            }
        }
    }
    let vs = p1p2.cross(&(p1 - c1));
    if re3(&vs).norm() == 0.0 {
        return Err(WrapAction::NoWrap);
    }
    Ok((unit(&vs), c1, start))
}

/// The ellipse where the plane `n · x = h` (unit `n`) cuts the ellipsoid of semi-axes `a`:
/// centre `C` and semi-axes `A e₁`, `B e₂` (`x(θ) = C + A cos θ e₁ + B sin θ e₂`), or `None`
/// if the plane misses it.
struct PlaneEllipse {
    centre: V3,
    e1: V3,
    e2: V3,
    a: f64,
    b: f64,
}

impl PlaneEllipse {
    fn new(axes: &V3, n: &V3, h: f64) -> Option<PlaneEllipse> {
        let k = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
        let u = n.cross(&k).normalize();
        let v = n.cross(&u);
        let x0 = n * h;
        let d = |p: &V3, q: &V3| p.component_div(axes).dot(&q.component_div(axes));
        let qm = Matrix2::new(d(&u, &u), d(&u, &v), d(&u, &v), d(&v, &v));
        let bv = Vector2::new(d(&u, &x0), d(&v, &x0));
        let c = d(&x0, &x0) - 1.0;
        let w0 = -qm.try_inverse()? * bv;
        let level = -(bv.dot(&w0)) - c; // (w − w0)ᵀ Q (w − w0) = bᵀQ⁻¹b − c
        if level <= 0.0 {
            return None;
        }
        let eig = qm.symmetric_eigen();
        let (l1, l2) = (eig.eigenvalues[0], eig.eigenvalues[1]);
        let (v1, v2) = (eig.eigenvectors.column(0), eig.eigenvectors.column(1));
        let e1 = (u * v1[0] + v * v1[1]).normalize();
        let e2 = n.cross(&e1);
        // e2 is ±(u v2[0] + v v2[1]); either sign describes the same ellipse.
        let _ = v2;
        Some(PlaneEllipse {
            centre: x0 + u * w0[0] + v * w0[1],
            e1,
            e2,
            a: (level / l1).sqrt(),
            b: (level / l2).sqrt(),
        })
    }

    fn at(&self, theta: f64) -> V3 {
        self.centre + self.e1 * (self.a * theta.cos()) + self.e2 * (self.b * theta.sin())
    }

    /// Parameter of a point of the plane, as seen from the centre in the ellipse's scaling.
    fn param(&self, p: &V3) -> f64 {
        let d = p - self.centre;
        (d.dot(&self.e2) / self.b).atan2(d.dot(&self.e1) / self.a)
    }

    /// The two tangent points from `p` (in the plane, outside the ellipse) as parameters.
    fn tangents(&self, p: &V3) -> Option<[f64; 2]> {
        let d = p - self.centre;
        let (xi, eta) = (d.dot(&self.e1) / self.a, d.dot(&self.e2) / self.b);
        let r = xi.hypot(eta);
        if r <= 1.0 {
            return None;
        }
        let phi = eta.atan2(xi);
        let da = (1.0 / r).acos();
        Some([phi + da, phi - da])
    }
}

/// OpenSim's tangency iteration stops below this sum of squared residuals
/// (`ELLIPSOID_TINY`, scaled coordinates).
const TANGENT_TOLERANCE: f64 = 1e-8;
/// OpenSim's outer and inner step limits of the tangency iteration.
const TANGENT_STEPS: usize = 50;
const TANGENT_INNER_STEPS: usize = 1000;

/// The tangent point from `p` (outside) to the ellipse where the plane `vs · x + vs4 = 0`
/// cuts the ellipsoid of semi-axes `a` (scaled coordinates), as OpenSim's
/// `WrapEllipsoid::calcTangentPoint` finds it from `start`: the unknowns `(r, d)` and the
/// residuals `e = (vs·r + vs4, Σ(rᵢ/aᵢ)² − 1, ∇·r + d, ∇·p + d)`, `∇ = 2r/a²` (in the plane,
/// on the surface, `p` in the tangent plane at `r`), reduced by Levenberg–Marquardt steps
/// `δ = w (JᵀJ + α diag JᵀJ)⁻¹(−Jᵀe)/16` (`w = 1 − cos¹⁰⁰` of the angle at `p` between
/// `r` and the centre, 1 when that cosine is under 0.1), `α` raised fourfold until the
/// residual falls, then the step repeated at doubling lengths while it keeps falling, until
/// `|e|² ≤` [`TANGENT_TOLERANCE`]. A point within 10⁻⁴ of the surface is its own tangent
/// point. The result is within the tolerance of the exact tangent point; matching OpenSim's
/// to round-off keeps its paths' lengths (the tangent points also end the other obstacles'
/// segments of a path).
fn opensim_tangent(a: &V3, p: &V3, start: &V3, vs: &V3, vs4: f64) -> V3 {
    let a2 = a.component_mul(a);
    if (p.component_div(a).norm_squared() - 1.0).abs() < ON_SURFACE_TOLERANCE {
        return *p;
    }
    let residuals = |r: &V3, d: f64| -> [f64; 4] {
        let g = (r * 2.0).component_div(&a2);
        [vs.dot(r) + vs4, r.component_div(a).norm_squared() - 1.0, g.dot(r) + d, g.dot(p) + d]
    };
    let norm2 = |e: &[f64; 4]| e.iter().map(|x| x * x).sum::<f64>();
    let mut r = *start;
    let mut d = -(r * 2.0).component_div(&a2).dot(&r);
    let mut e = residuals(&r, d);
    let mut ssq_old = norm2(&e);
    let mut ssq = ssq_old;
    let mut alpha = 0.01;
    let pm = p.normalize();
    for _ in 0..TANGENT_STEPS {
        if ssq <= TANGENT_TOLERANCE {
            break;
        }
        // J^T (rows: r₁, r₂, r₃, d; columns: the residuals).
        let mut jt = nalgebra::Matrix4::<f64>::zeros();
        for i in 0..3 {
            jt[(i, 0)] = vs[i];
            jt[(i, 1)] = 2.0 * r[i] / a2[i];
            jt[(i, 2)] = 4.0 * r[i] / a2[i];
            jt[(i, 3)] = 2.0 * p[i] / a2[i];
        }
        jt[(3, 2)] = 1.0;
        jt[(3, 3)] = 1.0;
        let pcos = (p - r).normalize().dot(&pm);
        let w = if pcos > 0.1 { 1.0 - pcos.powi(100) } else { 1.0 };
        let v = -(jt * nalgebra::Vector4::from(e));
        let mut jtj = jt * jt.transpose();
        let diag = jtj.diagonal();
        let mut step = nalgebra::Vector4::<f64>::zeros();
        let take = |r: &mut V3, d: &mut f64, step: &nalgebra::Vector4<f64>, k: f64| {
            *r += V3::new(step[0], step[1], step[2]) * k;
            *d += step[3] * k;
        };
        // Raise the damping until a step lowers the residual (steps accumulate, as OpenSim's).
        let mut inner = 0;
        while ssq >= ssq_old && inner < TANGENT_INNER_STEPS {
            for i in 0..4 {
                jtj[(i, i)] = diag[i] * (1.0 + alpha);
            }
            let Some(inv) = jtj.try_inverse() else { return r };
            step = inv * v * (w / 16.0);
            take(&mut r, &mut d, &step, 1.0);
            e = residuals(&r, d);
            ssq_old = ssq;
            ssq = norm2(&e);
            alpha *= 4.0;
            inner += 1;
        }
        alpha /= 8.0;
        // Repeat the step at doubling lengths while the residual keeps falling, then undo
        // the last.
        let mut k = 0.5;
        inner = 0;
        while ssq <= ssq_old && inner < TANGENT_INNER_STEPS {
            k *= 2.0;
            take(&mut r, &mut d, &step, k);
            e = residuals(&r, d);
            ssq_old = ssq;
            ssq = norm2(&e);
            inner += 1;
        }
        take(&mut r, &mut d, &step, -k);
        e = residuals(&r, d);
        ssq = norm2(&e);
        ssq_old = ssq;
    }
    r
}

/// Where the ray from `a0` in direction `dir` leaves the ellipsoid of semi-axes `axes`
/// (OpenSim's wrap points, `CalcDistanceOnEllipsoid`). A ray that misses (its origin
/// outside, where OpenSim's distance is not a number) is taken to its closest approach.
fn ray_exit<T: Scalar>(axes: &V3, a0: &Vec3<T>, dir: &Vec3<T>) -> Vec3<T> {
    let ax = lift::<T>(axes);
    let f1 = dir.component_div(&ax);
    let f2 = a0.component_div(&ax);
    let (aa, bb, cc) = (f1.dot(&f1), T::cst(2.0) * f1.dot(&f2), f2.dot(&f2) - T::one());
    let d = bb * bb - T::cst(4.0) * aa * cc;
    let root = if d.re() > 0.0 { d.sqrt() } else { T::zero() };
    a0 + dir * ((-bb + root) / (T::cst(2.0) * aa))
}

/// The wrap of segment `p1 → p2` (ellipsoid frame, m) over the ellipsoid of semi-axes
/// `radii` (m), allowed side `side` (see the module docs), on the real parts: whether it
/// wraps, and the plane with the discrete choices of the path in it.
pub(super) fn opensim_plane(
    radii: &V3,
    side: Option<(usize, f64)>,
    p1: &V3,
    p2: &V3,
    method: Method,
    roots: &mut FanRoots,
) -> (WrapAction, Option<Seed>) {
    let fan = method.fan;
    let factor = 3.0 / radii.sum();
    let (p1, p2, a) = (p1 * factor, p2 * factor, radii * factor);
    let p1e = p1.component_div(&a).norm_squared() - 1.0;
    let p2e = p2.component_div(&a).norm_squared() - 1.0;
    let (vs, c1, start) = match plane::<f64>(&a, side, &p1, &p2, fan, roots) {
        Ok(x) => x,
        Err(action) => return (action, None),
    };
    let Some(ell) = PlaneEllipse::new(&a, &vs, vs.dot(&c1)) else {
        return (WrapAction::NoWrap, None);
    };
    let tangent = |p: &V3, pe: f64| -> Option<V3> {
        if pe.abs() < ON_SURFACE_TOLERANCE {
            return Some(*p);
        }
        if method.opensim {
            return Some(opensim_tangent(&a, p, &start, &vs, -vs.dot(&c1)));
        }
        let [ta, tb] = ell.tangents(p)?;
        let (xa, xb) = (ell.at(ta), ell.at(tb));
        Some(if (xa - start).norm() <= (xb - start).norm() { xa } else { xb })
    };
    let (Some(t1), Some(t2)) = (tangent(&p1, p1e), tangent(&p2, p2e)) else {
        return (WrapAction::NoWrap, None);
    };

    // The arc swept by the ray from a0 (the plane's point on the axis most normal to it).
    let mut imax = 0;
    for i in 1..3 {
        if vs[i].abs() > vs[imax].abs() {
            imax = i;
        }
    }
    let mut a0 = V3::zeros();
    a0[imax] = vs.dot(&c1) / vs[imax];
    let ar1 = (t1 - a0).normalize();
    let ar2 = (t2 - a0).normalize();
    let phi0 = ar1.dot(&ar2).clamp(-1.0, 1.0).acos();
    let vsz = ar1.cross(&ar2).normalize();
    let vsy = vsz.cross(&ar1);
    let dir = |phi: f64| ar1 * phi.cos() + vsy * phi.sin();
    let arc_of = |far: bool| -> (f64, f64) {
        let sweep = if far { -(2.0 * PI - phi0) } else { phi0 };
        let m = ray_exit(&a, &a0, &dir(0.5 * sweep));
        let (th1, th2, thm) = (ell.param(&t1), ell.param(&t2), ell.param(&m));
        // The arc from th1 to th2 that passes through thm.
        let wrap_angle = |x: f64| (x - th1).rem_euclid(2.0 * PI);
        let (d2, dm) = (wrap_angle(th2), wrap_angle(thm));
        if dm <= d2 {
            (th1, th1 + d2)
        } else {
            (th1, th1 + d2 - 2.0 * PI)
        }
    };
    let mut far = false;
    let chord_m = (t1 - t2).norm() / factor;
    let segments = ((chord_m / SEGMENT_M) as usize).min(MAX_SEGMENTS);
    if side.is_some() && segments >= 2 {
        // OpenSim's wrong-way test on its first and last chords.
        let dphi = phi0 / segments as f64;
        let w1 = ray_exit(&a, &a0, &dir(dphi));
        let w2 = ray_exit(&a, &a0, &dir(phi0 - dphi));
        if (p1 - t1).dot(&(w1 - t1)) > 0.0 || (p2 - t2).dot(&(w2 - t2)) > 0.0 {
            far = true;
        }
    }
    let (th1, th_end) = arc_of(far);
    let seed = Seed { factor, normal: vs, start, long: (th_end - th1).abs() > PI, far, tangents: [t1, t2] };
    (WrapAction::Mandatory, Some(seed))
}

/// The conic where a plane cuts the ellipsoid, on any scalar type: plane points
/// `x = x₀ + w₁ u + w₂ v`, ellipse `(w − w₀)ᵀ Q (w − w₀) = k`, with `Q = L Lᵀ` (Cholesky) so
/// that `ξ = Lᵀ (w − w₀)/√k` runs on the unit circle, `ξ = (cos θ, sin θ)`.
struct Conic<T: Scalar> {
    x0: Vec3<T>,
    u: Vec3<T>,
    v: Vec3<T>,
    w0: [T; 2],
    l11: T,
    l21: T,
    l22: T,
    sk: T,
}

impl<T: Scalar> Conic<T> {
    /// The section of the ellipsoid `Σ (xᵢ/aᵢ)² = 1` by the plane `n · x = h` (unit `n`);
    /// `helper` is a fixed direction not parallel to `n` that orients the plane's basis.
    fn new(a: &V3, n: &Vec3<T>, h: T, helper: &V3) -> Option<Conic<T>> {
        let k = Vec3::new(T::cst(helper.x), T::cst(helper.y), T::cst(helper.z));
        let u = n.cross(&k);
        let u = u / u.dot(&u).sqrt();
        let v = n.cross(&u);
        let x0 = n * h;
        let d = |p: &Vec3<T>, q: &Vec3<T>| {
            p.x * q.x / T::cst(a.x * a.x) + p.y * q.y / T::cst(a.y * a.y) + p.z * q.z / T::cst(a.z * a.z)
        };
        let (q11, q12, q22) = (d(&u, &u), d(&u, &v), d(&v, &v));
        let (b1, b2) = (d(&u, &x0), d(&v, &x0));
        let c = d(&x0, &x0) - T::one();
        let det = q11 * q22 - q12 * q12;
        let w0 = [-(q22 * b1 - q12 * b2) / det, -(q11 * b2 - q12 * b1) / det];
        let level = -(b1 * w0[0] + b2 * w0[1]) - c;
        if level.re() <= 0.0 {
            return None;
        }
        let l11 = q11.sqrt();
        let l21 = q12 / l11;
        let l22 = (q22 - l21 * l21).sqrt();
        Some(Conic { x0, u, v, w0, l11, l21, l22, sk: level.sqrt() })
    }

    /// The point of parameter `θ`.
    fn at(&self, t: T) -> Vec3<T> {
        let (c, s) = (t.cos(), t.sin());
        // w − w₀ = √k L⁻ᵀ ξ, L⁻ᵀ = [[1/l11, −l21/(l11 l22)], [0, 1/l22]].
        let w2 = self.sk * s / self.l22;
        let w1 = (self.sk * c - self.l21 * w2) / self.l11;
        self.x0 + self.u * (self.w0[0] + w1) + self.v * (self.w0[1] + w2)
    }

    /// `|dx/dθ|` at `θ`.
    fn speed(&self, t: T) -> T {
        let (c, s) = (t.cos(), t.sin());
        let w2 = self.sk * c / self.l22;
        let w1 = (-(self.sk * s) - self.l21 * w2) / self.l11;
        (w1 * w1 + w2 * w2).sqrt()
    }

    /// The unit-circle coordinates `ξ` of a plane point.
    fn xi(&self, p: &Vec3<T>) -> (T, T) {
        let d = p - self.x0;
        let (w1, w2) = (d.dot(&self.u) - self.w0[0], d.dot(&self.v) - self.w0[1]);
        ((self.l11 * w1 + self.l21 * w2) / self.sk, self.l22 * w2 / self.sk)
    }

    /// The parameters of the two tangent points from `p` (`φ ± acos(1/|ξ|)`); `p` itself
    /// when it lies on (or, within the tolerance, inside) the ellipse.
    fn tangents(&self, p: &Vec3<T>) -> [T; 2] {
        let (x, y) = self.xi(p);
        let phi = y.atan2(x);
        let r = (x * x + y * y).sqrt();
        if r.re() <= 1.0 + 1e-12 {
            return [phi, phi];
        }
        let da = (T::one() / r).acos();
        [phi + da, phi - da]
    }

    /// Arc length over the parameter interval `[t0, t1]` (either order), by composite
    /// Gauss–Legendre quadrature of the speed.
    fn arc(&self, t0: T, t1: T) -> T {
        self.arc_with(t0, t1, ARC_PANELS)
    }

    /// [`Conic::arc`] on `panels` equal panels.
    fn arc_with(&self, t0: T, t1: T, panels: usize) -> T {
        // 8-point Gauss–Legendre on [−1, 1]: nodes ±X, weights W.
        const X: [f64; 4] =
            [0.183_434_642_495_649_8, 0.525_532_409_916_329, 0.796_666_477_413_626_7, 0.960_289_856_497_536_3];
        const W: [f64; 4] =
            [0.362_683_783_378_362, 0.313_706_645_877_887_3, 0.222_381_034_453_374_5, 0.101_228_536_290_376_3];
        let h = (t1 - t0) / T::cst(panels as f64);
        let mut s = T::zero();
        for k in 0..panels {
            let mid = t0 + h * T::cst(k as f64 + 0.5);
            for (x, w) in X.iter().zip(W) {
                let off = h * T::cst(0.5 * x);
                s += T::cst(w) * (self.speed(mid + off) + self.speed(mid - off));
            }
        }
        let l = s * h * T::cst(0.5);
        if l.re() < 0.0 {
            -l
        } else {
            l
        }
    }
}

/// The discrete choices of the path in OpenSim's plane, made once on the real parts: the
/// fixed direction that orients the plane's basis, the point the tangent points are picked
/// nearest to, and whether the arc is the long way round.
struct Branch {
    helper: V3,
    /// The points the tangent points from `p₁` and `p₂` are picked nearest to.
    near: [V3; 2],
    long: bool,
    /// Whether to integrate the ellipse's arc (the exact method; OpenSim's sums chords).
    arc: bool,
}

/// The planar path `p₁ → r₁ → arc → r₂ → p₂` in the plane of unit normal `n` through `p₁`
/// (and `p₂`): the tangent points are the ones nearer `start`, the arc the shorter of the two
/// between them (the longer for `long`); `(r₁, r₂, arc)` (scaled coordinates; the arc when
/// the branch asks for it).
fn planar_path<T: Scalar>(
    a: &V3,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
    n: &Vec3<T>,
    b: &Branch,
) -> Option<(Vec3<T>, Vec3<T>, Option<T>)> {
    let conic = Conic::new(a, n, n.dot(p1), &b.helper)?;
    let pick = |p: &Vec3<T>, near: &V3| {
        let [ta, tb] = conic.tangents(p);
        if (re3(&conic.at(ta)) - near).norm() <= (re3(&conic.at(tb)) - near).norm() {
            ta
        } else {
            tb
        }
    };
    let (t1, t2) = (pick(p1, &b.near[0]), pick(p2, &b.near[1]));
    // Parameter turn from t₁ to t₂ counter-clockwise, in [0, 2π); the short way is at most π.
    let d2 = (t2.re() - t1.re()).rem_euclid(2.0 * PI);
    let short = if d2 <= PI { d2 } else { d2 - 2.0 * PI };
    let sweep = if b.long { short - 2.0 * PI * short.signum() } else { short };
    let t_end = t2 + T::cst(sweep - (t2.re() - t1.re()));
    let (r1, r2) = (conic.at(t1), conic.at(t2));
    Some((r1, r2, b.arc.then(|| conic.arc(t1, t_end))))
}

/// Gauss–Legendre panels (8 nodes each) of the arc length integral; against 64 panels the
/// module tests measure the difference on arcs of arm26's ellipsoids.
const ARC_PANELS: usize = 8;

/// OpenSim's distance over the surface between the tangent points `r1`, `r2` of the plane
/// `n · x = h` (scaled coordinates; `factor` the scaling, m⁻¹): a chord `|r1 − r2|` under
/// [`SEGMENT_M`] is the distance; otherwise `N = ⌊|r1 − r2| / SEGMENT_M⌋` (at most
/// [`MAX_SEGMENTS`]) chords between the points where rays from the plane's point `a₀` on the
/// axis most normal to it leave the ellipsoid, at equal angles `φ₀/N` between `a₀r₁` and
/// `a₀r₂` (`−(2π − φ₀)/N` the far way round). The chords under-read the arc by about
/// `Σ sᵢ³/(24 ρᵢ²)` (chord `s`, radius of curvature `ρ`), as OpenSim's do.
fn chord_sum<T: Scalar>(a: &V3, n: &Vec3<T>, h: T, r1: &Vec3<T>, r2: &Vec3<T>, far: bool, factor: f64) -> T {
    let chord = nrm(&(r1 - r2));
    let len_m = chord.re() / factor;
    if len_m < SEGMENT_M {
        return chord;
    }
    let segs = ((len_m / SEGMENT_M) as usize).min(MAX_SEGMENTS);
    let mut imax = 0;
    for i in 1..3 {
        if n[i].re().abs() > n[imax].re().abs() {
            imax = i;
        }
    }
    let mut a0 = Vec3::<T>::zeros();
    a0[imax] = h / n[imax];
    let ar1 = unit(&(r1 - a0));
    let ar2 = unit(&(r2 - a0));
    let c = ar1.dot(&ar2);
    let c = if c.re() > 1.0 {
        T::one()
    } else if c.re() < -1.0 {
        -T::one()
    } else {
        c
    };
    let phi0 = c.acos();
    let dphi = if far { -(T::cst(2.0 * PI) - phi0) / T::cst(segs as f64) } else { phi0 / T::cst(segs as f64) };
    let vsz = unit_or_zero(&ar1.cross(&ar2));
    let vsy = vsz.cross(&ar1);
    let mut prev = *r1;
    let mut sum = T::zero();
    for i in 1..segs {
        let phi = dphi * T::cst(i as f64);
        let dir = ar1 * phi.cos() + vsy * phi.sin();
        let s = ray_exit(a, &a0, &dir);
        sum += nrm(&(s - prev));
        prev = s;
    }
    sum + nrm(&(r2 - prev))
}

/// The wrap of segment `p1 → p2` (ellipsoid frame, m) over the ellipsoid of semi-axes
/// `radii` (m), in OpenSim's wrapping plane ([`plane`]), as OpenSim computes it: OpenSim's
/// decisions (whether, the side, the tangent points, the arc's way round) are taken on the
/// real parts ([`opensim_plane`]); the tangent points and the arc are then computed on the
/// path's scalar type, with the plane's normal and point moving with the ends (every
/// closest-point root carries its implicit-function derivative, so dual numbers carry the
/// rates; under [`Method::opensim`] the values are OpenSim's iterates and the rates those of
/// the exact tangent points). The planar path is not a geodesic, so its length is not stationary in the
/// tangent points: the moment arms the path kernel takes from the straight segments are
/// OpenSim's (`computeMomentArm`, a unit tension along the straight segments with the
/// tangent points fixed on the ellipsoid), not `−∂L/∂q` of this length.
pub(super) fn wrap<T: Scalar>(
    radii: &V3,
    side: Option<(usize, f64)>,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
    wrapping: Wrapping,
) -> (WrapAction, Option<super::Contact<T>>) {
    wrap_with(radii, side, p1, p2, Method::of(wrapping))
}

/// [`wrap`] by `method`.
fn wrap_with<T: Scalar>(
    radii: &V3,
    side: Option<(usize, f64)>,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
    method: Method,
) -> (WrapAction, Option<super::Contact<T>>) {
    let fan = method.fan;
    let mut roots = FanRoots::new();
    let (action, seed) = opensim_plane(radii, side, &re3(p1), &re3(p2), method, &mut roots);
    let Some(seed) = seed else { return (action, None) };
    let f = seed.factor;
    let a = radii * f;
    let helper = if seed.normal.x.abs() < 0.9 { V3::x() } else { V3::y() };
    // OpenSim's iteration may end at the other tangent point than the one nearer its start:
    // the exact tangent points (which carry the rates) are the ones nearer its results.
    let near = if method.opensim { seed.tangents } else { [seed.start; 2] };
    let b = Branch { helper, near, long: seed.long, arc: !method.opensim };
    let (s1, s2) = (p1 * T::cst(f), p2 * T::cst(f));
    // On real numbers the plane is the one `opensim_plane` just found (the same computation);
    // on dual numbers it is recomputed to carry its rate.
    let normal = if T::REAL {
        Some(lift(&seed.normal))
    } else {
        plane::<T>(&a, side, &s1, &s2, fan, &mut roots).ok().map(|(n, _, _)| n)
    };
    let Some(n) = normal else { return (WrapAction::NoWrap, None) };
    let Some((r1, r2, arc)) = planar_path(&a, &s1, &s2, &n, &b) else { return (WrapAction::NoWrap, None) };
    let (r1, r2, arc) = if let Some(arc) = arc {
        (r1, r2, arc)
    } else {
        // OpenSim's tangent points on the real parts, their rates those of the exact ones
        // (the two differ by the iteration's tolerance, a constant offset here).
        let r1 = r1 + lift(&(seed.tangents[0] - re3(&r1)));
        let r2 = r2 + lift(&(seed.tangents[1] - re3(&r2)));
        let arc = chord_sum(&a, &n, n.dot(&s1), &r1, &r2, seed.far, f);
        (r1, r2, arc)
    };
    let back = T::cst(1.0 / f);
    (action, Some(super::Contact { r1: r1 * back, r2: r2 * back, arc: arc * back }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Dual;

    /// A small deterministic generator of uniform numbers in [0, 1).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn point(&mut self, radii: &V3, lo: f64, hi: f64) -> V3 {
            let d = V3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5).normalize();
            d.component_mul(radii) * (lo + (hi - lo) * self.next())
        }
    }

    const OPENSIM: Method = Method { fan: FanRule::OpenSim, opensim: true };
    const EXACT: Method = Method { fan: FAN, opensim: false };

    /// `(radii, side, p1, p2)`.
    type Case = (V3, Option<(usize, f64)>, V3, V3);

    /// Wrapped segments over arm26's ellipsoids (TRIlonghh, BIClonghh) and a one-sided one:
    /// `(radii, side, p1, p2)` for the segments that wrap.
    fn cases() -> Vec<Case> {
        let mut g = Lcg(7);
        let mut out = Vec::new();
        for radii in [V3::new(0.035, 0.02, 0.02), V3::new(0.025, 0.02, 0.02), V3::new(0.035, 0.02, 0.045)] {
            for side in [None, Some((1, 1.0)), Some((0, -1.0))] {
                let mut found = 0;
                while found < 60 {
                    let (p1, p2) = (g.point(&radii, 1.1, 4.0), g.point(&radii, 1.1, 4.0));
                    if let (WrapAction::Mandatory, Some(_)) = wrap_with::<f64>(&radii, side, &p1, &p2, OPENSIM) {
                        out.push((radii, side, p1, p2));
                        found += 1;
                    }
                }
            }
        }
        out
    }

    fn length(c: &super::super::Contact<f64>, p1: &V3, p2: &V3) -> f64 {
        (c.r1 - p1).norm() + c.arc + (p2 - c.r2).norm()
    }

    #[test]
    fn the_fans_side_by_side_roots_are_bit_identical_to_each_solve_alone() {
        // FAN_LANES root problems of one ellipsoid per call (scaled as opensim_plane scales
        // it), points inside and outside at every distance so that the lanes stop after
        // different numbers of steps; every third lane not live.
        let mut g = Lcg(11);
        let (mut calls, mut moved) = (0, 0);
        for radii in [V3::new(0.035, 0.02, 0.02), V3::new(0.025, 0.02, 0.02), V3::new(0.035, 0.02, 0.045)] {
            let a = radii * (3.0 / radii.sum());
            let a2 = a.component_mul(&a);
            for _ in 0..200 {
                let mut problems = [RootProblem { a2, c: V3::zeros(), cold: 0.0 }; FAN_LANES];
                let mut live = [false; FAN_LANES];
                let mut t = [0.0; FAN_LANES];
                for l in 0..FAN_LANES {
                    problems[l] = RootProblem::of(&a, &g.point(&a, 0.05, 6.0));
                    live[l] = (calls + l) % 3 != 0;
                    t[l] = if live[l] { problems[l].cold } else { -1.0 - l as f64 };
                }
                let start = t;
                newton_roots(&a2, &problems.map(|p| p.c), &mut t, live);
                for l in 0..FAN_LANES {
                    if live[l] {
                        let mut alone = [problems[l].cold];
                        newton_roots(&a2, &[problems[l].c], &mut alone, [true]);
                        assert_eq!(
                            t[l].to_bits(),
                            alone[0].to_bits(),
                            "lane {l}: {} side by side, {} alone",
                            t[l],
                            alone[0]
                        );
                        assert!(problems[l].poly(t[l]).0.abs() < NEWTON_TOLERANCE, "lane {l} did not converge");
                        moved += usize::from(t[l] != start[l]);
                    } else {
                        assert_eq!(t[l].to_bits(), start[l].to_bits(), "lane {l} is not live and was changed");
                    }
                }
                calls += 1;
            }
        }
        // Most live lanes take at least one Newton step from OpenSim's start.
        assert!(moved > calls * FAN_LANES / 2, "only {moved} live lanes moved");
    }

    #[test]
    fn the_gauss_fan_gives_opensims_300_sample_plane_and_length() {
        // OpenSim's fan is a 298-point midpoint sum of the mean direction to the surface along
        // the chord; the path uses the Gauss–Legendre quadrature of the same mean.
        let (mut worst_angle, mut worst_len) = (0.0f64, 0.0f64);
        let mut all = Vec::new();
        for (radii, side, p1, p2) in cases() {
            let fan300 = Method { fan: FanRule::OpenSim, opensim: false };
            let (_, s300) = opensim_plane(&radii, side, &p1, &p2, fan300, &mut FanRoots::new());
            let (_, sg) = opensim_plane(&radii, side, &p1, &p2, EXACT, &mut FanRoots::new());
            let (s300, sg) = (s300.unwrap(), sg.unwrap());
            worst_angle = worst_angle.max(s300.normal.cross(&sg.normal).norm());
            let (_, c300) = wrap_with::<f64>(&radii, side, &p1, &p2, fan300);
            let (_, cg) = wrap_with::<f64>(&radii, side, &p1, &p2, EXACT);
            let d = (length(&c300.unwrap(), &p1, &p2) - length(&cg.unwrap(), &p1, &p2)).abs();
            worst_len = worst_len.max(d);
            all.push((d, radii, side, p1, p2));
        }
        all.sort_by(|x, y| x.0.total_cmp(&y.0));
        let n = all.len();
        eprintln!("quantiles {:e} {:e} {:e} {:e}", all[n / 2].0, all[9 * n / 10].0, all[99 * n / 100].0, all[n - 1].0);
        for x in &all[n - 5..] {
            eprintln!("{x:?}");
        }
        eprintln!("fan {FAN:?} vs 300 samples: plane normals {worst_angle:.1e} rad, lengths {worst_len:.1e} m");
        // Measured (540 random segments): median 1.8e-11 m, 90 % 2.2e-6 m, 99 % 3.3e-4 m,
        // worst 0.11 m (a one-sided ellipsoid). The tail is open (not yet examined).
        let within = all.iter().filter(|x| x.0 < 3e-6).count();
        assert!(within * 10 >= 9 * n, "only {within} of {n} lengths within 3e-6 m of the 300-sample fan");
    }

    #[test]
    fn the_arc_quadrature_is_converged() {
        let mut worst = 0.0f64;
        for (radii, side, p1, p2) in cases() {
            let (_, seed) = opensim_plane(&radii, side, &p1, &p2, EXACT, &mut FanRoots::new());
            let seed = seed.unwrap();
            let a = radii * seed.factor;
            let helper = if seed.normal.x.abs() < 0.9 { V3::x() } else { V3::y() };
            let conic = Conic::<f64>::new(&a, &seed.normal, seed.normal.dot(&(p1 * seed.factor)), &helper).unwrap();
            for (t0, t1) in [(0.3, 1.1), (-0.5, 2.9), (1.0, 1.0 + 2.0 * PI - 0.2)] {
                let (l, exact) = (conic.arc(t0, t1), conic.arc_with(t0, t1, 64));
                worst = worst.max((l - exact).abs() / exact);
            }
        }
        eprintln!("arc quadrature with {ARC_PANELS} panels vs 64: relative {worst:.1e}");
        assert!(worst < 1e-10, "{worst:e}");
    }

    /// Quantiles (50, 90, 99, 100 %) of `|central difference − dual rate|` of the wrapped
    /// length along a fixed direction of both ends, difference step `h` (m).
    fn rate_errors(wrapping: Wrapping, h: f64) -> [f64; 4] {
        let mut er = Vec::new();
        for (radii, side, p1, p2) in cases() {
            // The length and OpenSim's number of chords.
            let len = |x1: &V3, x2: &V3| {
                wrap::<f64>(&radii, side, x1, x2, wrapping)
                    .1
                    .map(|c| (length(&c, x1, x2), ((c.r1 - c.r2).norm() / SEGMENT_M) as usize))
            };
            let (v1, v2) = (V3::new(0.3, -0.2, 0.5), V3::new(-0.1, 0.4, 0.2));
            let dual = |p: &V3, v: &V3| Vec3::new(Dual::new(p.x, v.x), Dual::new(p.y, v.y), Dual::new(p.z, v.z));
            let (_, cd) = wrap::<Dual>(&radii, side, &dual(&p1, &v1), &dual(&p2, &v2), wrapping);
            let cd = cd.unwrap();
            let ld = nrm(&(cd.r1 - dual(&p1, &v1))) + cd.arc + nrm(&(dual(&p2, &v2) - cd.r2));
            let (Some((a, na)), Some((b, nb))) =
                (len(&(p1 + v1 * h), &(p2 + v2 * h)), len(&(p1 - v1 * h), &(p2 - v2 * h)))
            else {
                continue;
            };
            if wrapping == Wrapping::Opensim && na != nb {
                // OpenSim's distance jumps where its number of chords changes.
                continue;
            }
            er.push(((a - b) / (2.0 * h) - ld.du).abs());
        }
        er.sort_by(|x, y| x.total_cmp(y));
        let m = er.len();
        assert!(m > 100, "only {m} wrapped cases");
        let q = [er[m / 2], er[9 * m / 10], er[99 * m / 100], er[m - 1]];
        eprintln!("{wrapping:?}, h = {h:e} m: rate error quantiles {:e} {:e} {:e} {:e}", q[0], q[1], q[2], q[3]);
        q
    }

    #[test]
    fn the_wrapped_length_rates_are_its_derivatives() {
        // Measured: rates median 4e-11 m/s, 90 % 6e-9, 99 % 9e-5, worst 3.2e-3 (non-smooth
        // points of OpenSim's construction within the difference step, not yet located).
        let q = rate_errors(Wrapping::Exact, 1e-6);
        assert!(q[1] < 1e-6, "90 % of rates within {:e} m/s", q[1]);
    }

    #[test]
    fn opensims_wrapped_length_rates_are_its_derivatives_beyond_its_tolerances() {
        // OpenSim's tangent points come from an iteration that stops within its tolerance
        // (about 1e-5 m), so its length is smooth only to about 1e-9 m and the differences
        // take a larger step (cases where the number of chords changes within it skipped).
        // The rates are the exact tangent points' with the chords'. Measured: median
        // 1.1e-6 m/s, 90 % 7.4e-5 (the difference step's truncation where tangent points
        // move fast), 99 % 3.6e-2.
        let q = rate_errors(Wrapping::Opensim, 1e-4);
        assert!(q[0] < 1e-5 && q[1] < 2e-4, "median and 90 % of rates within {:e}, {:e} m/s", q[0], q[1]);
    }

    #[test]
    fn opensims_tangent_points_are_tangent_and_its_chords_under_read_the_arc() {
        // Each iterated tangent point lies on one of the two exact tangent points from its end
        // (within the iteration's tolerance; not always the one nearer the start); where both
        // are the exact ones, the chords are shorter than the arc by about Σ s³/(24 ρ²).
        let exact_fan300 = Method { fan: FanRule::OpenSim, opensim: false };
        let (mut worst_point, mut worst_excess, mut other) = (0.0f64, f64::NEG_INFINITY, 0);
        let mut short_by = Vec::new();
        for (radii, side, p1, p2) in cases() {
            let (_, exact) = opensim_plane(&radii, side, &p1, &p2, exact_fan300, &mut FanRoots::new());
            let (_, os) = opensim_plane(&radii, side, &p1, &p2, OPENSIM, &mut FanRoots::new());
            let (exact, os) = (exact.unwrap(), os.unwrap());
            assert_eq!(exact.normal, os.normal);
            let f = exact.factor;
            let a = radii * f;
            let ell = PlaneEllipse::new(&a, &exact.normal, exact.normal.dot(&(p1 * f))).unwrap();
            let mut same = true;
            for (k, p) in [p1, p2].iter().enumerate() {
                let [ta, tb] = ell.tangents(&(p * f)).unwrap();
                let d = (ell.at(ta) - os.tangents[k]).norm().min((ell.at(tb) - os.tangents[k]).norm()) / f;
                worst_point = worst_point.max(d);
                same &= (exact.tangents[k] - os.tangents[k]).norm() / f < 1e-4;
            }
            if !same {
                other += 1;
                continue;
            }
            if os.long != os.far {
                // The exact arc goes the other way round (seen from the centre of the plane's
                // ellipse) than OpenSim's rays from a₀.
                continue;
            }
            let (_, ce) = wrap_with::<f64>(&radii, side, &p1, &p2, exact_fan300);
            let (_, co) = wrap_with::<f64>(&radii, side, &p1, &p2, OPENSIM);
            let (ce, co) = (ce.unwrap(), co.unwrap());
            worst_excess = worst_excess.max(co.arc - ce.arc);
            short_by.push((ce.arc - co.arc) / ce.arc);
        }
        short_by.sort_by(|x, y| x.total_cmp(y));
        let n = short_by.len();
        eprintln!(
            "tangent points within {worst_point:.1e} m of exact ones ({other} of {} at the other one); \
             chords short of the arc by {:.1e} (median) to {:.1e} (relative)",
            n + other,
            short_by[n / 2],
            short_by[n - 1]
        );
        assert!(worst_point < 3e-5, "{worst_point:e}");
        assert!(other * 10 < n, "{other} of {} at the other tangent point", n + other);
        // Chords are shorter than the arc through the same ends; these ends differ by the
        // iteration's tolerance.
        assert!(worst_excess < 2.0 * worst_point, "chords longer than the arc by {worst_excess:e} m");
        assert!(short_by[n - 1] < 1e-2, "{:e}", short_by[n - 1]);
    }
}
