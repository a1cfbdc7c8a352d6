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
//! 3. the tangent point from each end to the plane's ellipse on `c₁`'s side;
//! 4. the arc of that ellipse between them, swept by a ray from the plane's point on the axis
//!    most normal to it, the short way, or the far way when a one-sided wrap would otherwise
//!    double back.
//!
//! Closest points follow Eberly's Newton iteration (Graphics Gems IV), with OpenSim's
//! special cases for points on a coordinate plane. Where OpenSim solves the tangency by a
//! damped Gauss–Newton iteration and sums 1 mm chords, this module uses the closed form of
//! the plane ellipse and a Gauss–Legendre integral (smooth in the configuration; the two
//! agree to a few µm).

use super::{sign, WrapAction};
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
}

/// The closest point on the ellipse `(x/a)² + (y/b)² = 1` to `(u, v)` (Eberly; OpenSim's
/// handling of points on the axes).
fn closest_on_ellipse(a: f64, b: f64, u: f64, v: f64) -> (f64, f64) {
    let (a2, b2) = (a * a, b * b);
    let near_x = u.abs() <= ROUNDOFF;
    let near_y = v.abs() <= ROUNDOFF;
    if near_x && near_y {
        return if a < b { (if u < 0.0 { -a } else { a }, v) } else { (u, if v < 0.0 { -b } else { b }) };
    }
    if near_x {
        if a >= b || v.abs() >= b - a2 / b {
            return (u, if v >= 0.0 { b } else { -b });
        }
        let y = b2 * v / (b2 - a2);
        let ydb = y / b;
        return (a * (1.0 - ydb * ydb).abs().sqrt(), y);
    }
    if near_y {
        if b >= a || u.abs() >= a - b2 / a {
            return (if u >= 0.0 { a } else { -a }, v);
        }
        let x = a2 * u / (a2 - b2);
        let xda = x / a;
        return (x, b * (1.0 - xda * xda).abs().sqrt());
    }
    let (a2u2, b2v2) = (a2 * u * u, b2 * v * v);
    let mut t = if (u / a).powi(2) + (v / b).powi(2) < 1.0 { 0.0 } else { a.max(b) * u.hypot(v) };
    let (mut p, mut q) = (t + a2, t + b2);
    for _ in 0..NEWTON_STEPS {
        p = t + a2;
        q = t + b2;
        let f = p * p * q * q - a2u2 * q * q - b2v2 * p * p;
        if f.abs() < NEWTON_TOLERANCE {
            break;
        }
        let fp = 2.0 * (p * q * (p + q) - a2u2 * q - b2v2 * p);
        t -= f / fp;
    }
    (a2 * u / p, b2 * v / q)
}

/// The closest point on the ellipsoid of semi-axes `a` to `u` (Eberly); a point on a
/// coordinate plane (or `special` given) reduces to that plane's ellipse.
fn closest_point(a: &V3, u: &V3, special: Option<usize>) -> V3 {
    let special = special.or_else(|| {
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
    });
    match special {
        Some(0) => {
            let (y, z) = closest_on_ellipse(a.y, a.z, u.y, u.z);
            V3::new(u.x, y, z)
        }
        Some(1) => {
            let (z, x) = closest_on_ellipse(a.z, a.x, u.z, u.x);
            V3::new(x, u.y, z)
        }
        Some(_) => {
            let (x, y) = closest_on_ellipse(a.x, a.y, u.x, u.y);
            V3::new(x, y, u.z)
        }
        None => {
            let a2 = a.component_mul(a);
            let c = a2.component_mul(&u.component_mul(u));
            let mut t = if u.component_div(a).norm_squared() < 1.0 { 0.0 } else { a.max() * u.norm() };
            let mut pqr = a2.add_scalar(t);
            for _ in 0..NEWTON_STEPS {
                pqr = a2.add_scalar(t);
                let (p, q, r) = (pqr.x, pqr.y, pqr.z);
                let f = (p * q * r).powi(2) - c.x * (q * r).powi(2) - c.y * (p * r).powi(2) - c.z * (p * q).powi(2);
                if f.abs() < NEWTON_TOLERANCE {
                    break;
                }
                let (pq, pr, qr) = (p * q, p * r, q * r);
                let fp = 2.0 * (pq * r * (qr + pr + pq) - c.x * qr * (q + r) - c.y * pr * (p + r) - c.z * pq * (p + q));
                t -= f / fp;
            }
            a2.component_mul(u).component_div(&pqr)
        }
    }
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

    /// Arc length from parameter `t0` to `t1` (signed sweep `t1 − t0`), by Gauss–Legendre
    /// quadrature of `|x′(θ)| = √(A² sin²θ + B² cos²θ)`.
    fn arc(&self, t0: f64, t1: f64) -> f64 {
        const PANELS: usize = 16;
        // 8-point Gauss–Legendre nodes and weights on [−1, 1].
        const X: [f64; 4] =
            [0.183_434_642_495_649_8, 0.525_532_409_916_329, 0.796_666_477_413_626_7, 0.960_289_856_497_536_3];
        const W: [f64; 4] =
            [0.362_683_783_378_362, 0.313_706_645_877_887_3, 0.222_381_034_453_374_5, 0.101_228_536_290_376_3];
        let h = (t1 - t0) / PANELS as f64;
        let speed = |t: f64| (self.a * t.sin()).hypot(self.b * t.cos());
        let mut s = 0.0;
        for k in 0..PANELS {
            let mid = t0 + h * (k as f64 + 0.5);
            for (x, w) in X.iter().zip(W) {
                s += w * (speed(mid + 0.5 * h * x) + speed(mid - 0.5 * h * x));
            }
        }
        (s * 0.5 * h).abs()
    }
}

/// Where the ray from `a0` in direction `dir` leaves the ellipsoid (OpenSim's wrap points).
fn ray_exit(axes: &V3, a0: &V3, dir: &V3) -> V3 {
    let f1 = dir.component_div(axes);
    let f2 = a0.component_div(axes);
    let (aa, bb, cc) = (f1.dot(&f1), 2.0 * f1.dot(&f2), f2.dot(&f2) - 1.0);
    let mu = (-bb + (bb * bb - 4.0 * aa * cc).max(0.0).sqrt()) / (2.0 * aa);
    a0 + dir * mu
}

/// The wrap of segment `p1 → p2` (ellipsoid frame, m) over the ellipsoid of semi-axes
/// `radii` (m), allowed side `side` (see the module docs).
pub(super) fn opensim_plane(radii: &V3, side: Option<(usize, f64)>, p1: &V3, p2: &V3) -> (WrapAction, Option<Seed>) {
    let factor = 3.0 / radii.sum();
    let (p1, p2, a) = (p1 * factor, p2 * factor, radii * factor);
    let p1e = p1.component_div(&a).norm_squared() - 1.0;
    let p2e = p2.component_div(&a).norm_squared() - 1.0;
    if p1e < -INSIDE_TOLERANCE || p2e < -INSIDE_TOLERANCE {
        return (WrapAction::InsideRadius, None);
    }
    let p1p2 = p1 - p2;
    if (p1.normalize().dot(&p2.normalize()) - 1.0).abs() < COLLINEAR_TOLERANCE {
        return (WrapAction::NoWrap, None);
    }
    // Crossings p2 + l (p1 − p2) of the surface, both strictly inside the segment.
    let f1 = p1p2.component_div(&a);
    let f2 = p2.component_div(&a);
    let (aa, bb, cc) = (f1.dot(&f1), 2.0 * f1.dot(&f2), f2.dot(&f2) - 1.0);
    let disc = bb * bb - 4.0 * aa * cc;
    if disc < 0.0 {
        return (WrapAction::NoWrap, None);
    }
    let l1 = (-bb + disc.sqrt()) / (2.0 * aa);
    let l2 = (-bb - disc.sqrt()) / (2.0 * aa);
    if !(0.0 < l1 && l1 < 1.0 && 0.0 < l2 && l2 < 1.0) {
        return (WrapAction::NoWrap, None);
    }
    let r1 = p2 + p1p2 * l1;
    let r2 = p2 + p1p2 * l2;
    let r1r2 = r2 - r1;

    // The wrapping plane's surface point c1 (hybrid method).
    let unit = p1p2.normalize();
    let mut mu = unit.abs();
    let mut t = V3::zeros();
    let mut frans = [V3::zeros(); 3];
    let mut frans_sv = [V3::zeros(); 3];
    for i in 0..3 {
        t[i] = -r1[i] / r1r2[i];
        frans_sv[i] = r1 + r1r2 * t[i];
        frans[i] = closest_point(&a, &frans_sv[i], Some(i));
    }
    let mut best = 0;
    for i in 1..3 {
        if mu[i] > mu[best] {
            best = i;
        }
    }
    if mu[best] > MU_BLEND_MIN {
        let tb = t[best];
        let s = if !(0.0..=1.0).contains(&tb) {
            0.0
        } else if tb < BOUNDARY_BLEND {
            tb / BOUNDARY_BLEND
        } else if tb > 1.0 - BOUNDARY_BLEND {
            (1.0 - tb) / BOUNDARY_BLEND
        } else {
            1.0
        };
        if s < 1.0 {
            mu[best] = MU_BLEND_MIN + s * (mu[best] - MU_BLEND_MIN);
        }
    }
    let mub = mu[best];
    let mut c1 = if mub > MU_BLEND_MIN { frans[best] } else { V3::zeros() };
    // OpenSim starts the fan weight at −∞ and leaves it there for Frans' point alone (its
    // "unset" test compares −∞ with −∞ by difference, which is never true).
    let mut fan_weight = f64::NEG_INFINITY;
    if mub < MU_BLEND_MAX {
        let mid = r1 + r1r2 * 0.5;
        let mut v_sum = V3::zeros();
        for i in 1..FAN_SAMPLES - 1 {
            let sv = r1 + r1r2 * (i as f64 / FAN_SAMPLES as f64);
            let c = closest_point(&a, &sv, None);
            v_sum += (c - sv).normalize();
        }
        let toward = mid + v_sum.normalize();
        if mub <= MU_BLEND_MIN {
            c1 = closest_point(&a, &toward, None);
            fan_weight = 1.0;
        } else {
            let tt = (mub - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
            let fan = closest_point(&a, &toward, None);
            c1 = closest_point(&a, &(c1 * tt + fan * (1.0 - tt)), None);
            fan_weight = 1.0 - tt;
        }
    }
    let mut start = c1;
    if let Some((k, s)) = side {
        if sign(c1[k]) != s {
            let orig = c1[k];
            c1[k] = -c1[k];
            start = c1;
            fan_weight = fan_weight.min(1.0);
            if fan_weight > 0.0 {
                let bisection = 0.5 * (orig + c1[k]);
                c1[k] += fan_weight * (bisection - c1[k]);
                c1 = closest_point(&a, &c1, None);
            }
        }
    }

    // The plane through p1, p2 and c1, and its ellipse.
    let vs = p1p2.cross(&(p1 - c1));
    if vs.norm() == 0.0 {
        return (WrapAction::NoWrap, None);
    }
    let vs = vs.normalize();
    let Some(ell) = PlaneEllipse::new(&a, &vs, vs.dot(&c1)) else {
        return (WrapAction::NoWrap, None);
    };
    let tangent = |p: &V3, pe: f64| -> Option<V3> {
        if pe.abs() < ON_SURFACE_TOLERANCE {
            return Some(*p);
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
    let seed = Seed { factor, normal: vs, start, long: (th_end - th1).abs() > PI };
    let _ = ell.arc(th1, th_end);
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
        const PANELS: usize = 16;
        // 8-point Gauss–Legendre on [−1, 1]: nodes ±X, weights W.
        const X: [f64; 4] =
            [0.183_434_642_495_649_8, 0.525_532_409_916_329, 0.796_666_477_413_626_7, 0.960_289_856_497_536_3];
        const W: [f64; 4] =
            [0.362_683_783_378_362, 0.313_706_645_877_887_3, 0.222_381_034_453_374_5, 0.101_228_536_290_376_3];
        let h = (t1 - t0) / T::cst(PANELS as f64);
        let mut s = T::zero();
        for k in 0..PANELS {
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

/// The planar path `p₁ → r₁ → arc → r₂ → p₂` in the plane through `p₁`, `p₂` turned by `ψ`
/// about `p₁p₂` from the reference normal `reference` (made normal to `p₁p₂`); the tangent
/// points are the ones nearer `start`, the arc the shorter of the two between them (the
/// longer for `long`); `(r₁, r₂, arc, total)` (scaled coordinates). The side is decided by
/// the arc's extent, not by a point on it: when the arc is short, a point on OpenSim's arc
/// can fall outside the arc of a turned plane and send the path the long way round.
struct Branch {
    reference: V3,
    helper: V3,
    start: V3,
    long: bool,
}

fn planar_path<T: Scalar>(a: &V3, p1: &Vec3<T>, p2: &Vec3<T>, psi: T, b: &Branch) -> Option<(Vec3<T>, Vec3<T>, T, T)> {
    let lift = |v: &V3| Vec3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z));
    let e = p2 - p1;
    let e = e / e.dot(&e).sqrt();
    let c = lift(&b.reference);
    let n0 = c - e * c.dot(&e);
    let n0 = n0 / n0.dot(&n0).sqrt();
    let m0 = e.cross(&n0);
    let n = n0 * psi.cos() + m0 * psi.sin();
    let conic = Conic::new(a, &n, n.dot(p1), &b.helper)?;
    let re3 = |v: &Vec3<T>| V3::new(v.x.re(), v.y.re(), v.z.re());
    let pick = |p: &Vec3<T>| {
        let [ta, tb] = conic.tangents(p);
        if (re3(&conic.at(ta)) - b.start).norm() <= (re3(&conic.at(tb)) - b.start).norm() {
            ta
        } else {
            tb
        }
    };
    let (t1, t2) = (pick(p1), pick(p2));
    // Parameter turn from t₁ to t₂ counter-clockwise, in [0, 2π); the short way is at most π.
    let d2 = (t2.re() - t1.re()).rem_euclid(2.0 * PI);
    let short = if d2 <= PI { d2 } else { d2 - 2.0 * PI };
    let sweep = if b.long { short - 2.0 * PI * short.signum() } else { short };
    let t_end = t2 + T::cst(sweep - (t2.re() - t1.re()));
    let (r1, r2) = (conic.at(t1), conic.at(t2));
    let arc = conic.arc(t1, t_end);
    let (d1, d3) = (p1 - r1, p2 - r2);
    Some((r1, r2, arc, d1.dot(&d1).sqrt() + arc + d3.dot(&d3).sqrt()))
}

/// Step of the plane angle and of the ends for differences (rad; scaled units).
const FD_STEP: f64 = 1e-5;
/// Newton's iteration on the plane angle stops below this step (rad).
const PSI_TOLERANCE: f64 = 1e-12;
/// Newton steps at most, and the largest step (rad).
const MAX_NEWTON: usize = 40;
const MAX_STEP: f64 = 0.1;

/// The wrap of segment `p1 → p2` (ellipsoid frame, m) over the ellipsoid of semi-axes
/// `radii` (m). OpenSim decides whether and on which side the path wraps and gives the
/// starting plane ([`opensim_plane`]); sinew then turns the plane about the segment's ends
/// to the one of shortest path (the length is stationary in the plane angle `ψ`), so that
/// the length's derivatives are its partial derivatives at fixed `ψ`. Those are returned
/// as the gradient of the wrapped length with respect to both ends (central differences on
/// the path's scalar type, so dual numbers carry their rates), which the path kernel uses in
/// place of the straight segments' directions: the moment arms are exactly `−∂L/∂q`.
pub(super) fn wrap<T: Scalar>(
    radii: &V3,
    side: Option<(usize, f64)>,
    p1: &Vec3<T>,
    p2: &Vec3<T>,
) -> (WrapAction, Option<super::Contact<T>>) {
    let re3 = |v: &Vec3<T>| V3::new(v.x.re(), v.y.re(), v.z.re());
    let (action, seed) = opensim_plane(radii, side, &re3(p1), &re3(p2));
    let Some(seed) = seed else { return (action, None) };
    let f = seed.factor;
    let a = radii * f;
    let helper = if seed.normal.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let b = Branch { reference: seed.normal, helper, start: seed.start, long: seed.long };
    let (q1, q2) = (re3(p1) * f, re3(p2) * f);
    let len = |psi: f64| planar_path(&a, &q1, &q2, psi, &b).map(|r| r.3);
    let mut psi = 0.0;
    let mut curvature = None;
    for _ in 0..MAX_NEWTON {
        let (Some(lm), Some(l0), Some(lp)) = (len(psi - FD_STEP), len(psi), len(psi + FD_STEP)) else { break };
        let d1 = (lp - lm) / (2.0 * FD_STEP);
        let d2 = (lp - 2.0 * l0 + lm) / (FD_STEP * FD_STEP);
        if d2 <= 0.0 {
            break;
        }
        curvature = Some(d2);
        let step = (-d1 / d2).clamp(-MAX_STEP, MAX_STEP);
        match len(psi + step) {
            Some(l) if l <= l0 + 1e-15 => psi += step,
            _ => break,
        }
        if step.abs() < PSI_TOLERANCE {
            break;
        }
    }
    let (s1, s2) = (p1 * T::cst(f), p2 * T::cst(f));
    let lt = |x: T, s1: &Vec3<T>, s2: &Vec3<T>| planar_path(&a, s1, s2, x, &b).map(|r| r.3);
    // One Newton step on the path's scalar type: its derivative part is dψ/dt.
    let psi_t = match (curvature, lt(T::cst(psi - FD_STEP), &s1, &s2), lt(T::cst(psi + FD_STEP), &s1, &s2)) {
        (Some(d2), Some(lm), Some(lp)) => T::cst(psi) - (lp - lm) / T::cst(2.0 * FD_STEP * d2),
        _ => T::cst(psi),
    };
    let Some((r1, r2, arc, _)) = planar_path(&a, &s1, &s2, psi_t, &b) else { return (WrapAction::NoWrap, None) };
    // ∂L/∂p at fixed ψ, by central differences in each coordinate of each end.
    let mut g1 = Vec3::<T>::zeros();
    let mut g2 = Vec3::<T>::zeros();
    for k in 0..3 {
        let mut dk = Vec3::<T>::zeros();
        dk[k] = T::cst(FD_STEP);
        let d = |u: Option<T>, v: Option<T>| match (u, v) {
            (Some(u), Some(v)) => (u - v) / T::cst(2.0 * FD_STEP),
            _ => T::zero(),
        };
        g1[k] = d(lt(psi_t, &(s1 + dk), &s2), lt(psi_t, &(s1 - dk), &s2));
        g2[k] = d(lt(psi_t, &s1, &(s2 + dk)), lt(psi_t, &s1, &(s2 - dk)));
    }
    let back = T::cst(1.0 / f);
    (action, Some(super::Contact { r1: r1 * back, r2: r2 * back, arc: arc * back, grad: Some((g1, g2)) }))
}
