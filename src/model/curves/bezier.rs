//! Segmented quintic Bézier curves: the building block of Millard's muscle curves.
//!
//! Millard et al., *Flexing computational muscle*, J. Biomech. Eng. 135:021005 (2013),
//! Appendix; OpenSim's `SegmentedQuinticBezierToolkit` and `SmoothSegmentedFunction`.
//!
//! One segment is a planar quintic Bézier curve `(x(u), y(u))`, `u ∈ [0, 1]`,
//! `x(u) = Σᵢ C(5,i) (1−u)^{5−i} uⁱ xᵢ` (same for `y`). A *corner* segment joins
//! `(x₀, y₀)` with slope `dy/dx₀` to `(x₁, y₁)` with slope `dy/dx₁`: with `C` the
//! intersection of the two end tangents and `c` the (scaled) curviness, its control points are
//! `P₀, M₀, M₀, M₁, M₁, P₁` with `M₀ = P₀ + c (C − P₀)`, `M₁ = P₁ + c (C − P₁)`.
//! Value and slope at a given `x` need `u(x)`, found here by Newton's method safeguarded by
//! bisection (x(u) is monotone because its control points are); the slope is exact,
//! `dy/dx = y′(u)/x′(u)`. Outside its domain a curve continues linearly with its end slopes.

/// `√ε` of `f64`: OpenSim's threshold for parallel tangents in a corner.
const ROOT_EPS: f64 = 1.490_116_119_384_765_6e-8;
/// Newton/bisection iterations for `u(x)`: Newton converges in a handful, bisection alone
/// would need ~53; the cap only guarantees termination.
const MAX_ITER: usize = 100;

/// OpenSim's map from a user curviness in [0, 1] to the corner parameter:
/// `c = 0.1 + 0.8 curviness` (`SmoothSegmentedFunctionFactory::scaleCurviness`).
pub(crate) fn scale_curviness(curviness: f64) -> f64 {
    0.1 + 0.8 * curviness
}

/// One quintic Bézier segment: six control points, and for each coordinate what its inversion
/// starts from (its values at `u = k/16` and a cubic Hermite estimate of the inverse on each
/// interval between them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct QuinticBezier {
    /// x coordinates of the control points.
    pub x: [f64; 6],
    /// y coordinates of the control points.
    pub y: [f64; 6],
    x_inverse: Inverse,
    y_inverse: Inverse,
}

/// Intervals of the table that starts an inversion `u(x)`: Newton then starts inside an
/// interval of width `1/16` at the cubic Hermite estimate of the inverse ([`Inverse`]), one
/// step from round-off.
const TABLE_INTERVALS: usize = 16;

/// A `u` whose value is within this many `ε` (times the segment's largest end value) of the
/// target is the inverse: the quintic's own evaluation is no more accurate, so where it is
/// flat (a toe region starting with zero slope) Newton's last, linearly converging, steps
/// would only move `u` within what its value cannot tell apart.
const RESIDUAL_EPS: f64 = 2.0;

/// The largest slope `dU/dt` of the normalised inverse `U(t)` on a table interval that the
/// initial estimate uses: 3, the Fritsch–Carlson bound below which a cubic Hermite
/// interpolant of monotone data is monotone (Fritsch & Carlson, *Monotone piecewise cubic
/// interpolation*, SIAM J. Numer. Anal. 17:238, 1980). Where the quintic is nearly flat
/// (`p′ → 0`, the inverse's slope unbounded) the estimate is capped there and Newton's bracket
/// does the rest.
const HERMITE_MAX_SLOPE: f64 = 3.0;

/// The largest Newton step `s` (in `u`) taken without evaluating its end: with `|s| ≤ 10⁻⁶`
/// the cubic term of the residual, `|x‴| |s|³/6 ≤ 480 max|p| · 10⁻¹⁸/6 ≈ 8·10⁻¹⁷ max|p|`
/// (`|x‴| ≤ 60 · 8 max|p|`, eight times the largest control value bounding a third
/// difference), is below half the residual test's resolution ([`RESIDUAL_EPS`]).
const STEP_ACCEPT: f64 = 1e-6;

/// What inverting one coordinate `p(u)` of a segment (non-decreasing in `u`) starts from: its
/// values at `u_k = k/TABLE_INTERVALS` and, on each interval, the cubic Hermite interpolant of
/// the inverse `u(p)` through the interval's ends with slopes `1/p′(u_k)`, in the normalised
/// `t = (p − p_k)/(p_{k+1} − p_k)` and `U = (u − u_k)/Δu`:
/// `U(t) = t²(3 − 2t) + t(1 − t)² m₀ − t²(1 − t) m₁ = c₁t + c₂t² + c₃t³` with
/// `m = (p_{k+1} − p_k)/(Δu p′)` at each end (capped at [`HERMITE_MAX_SLOPE`]),
/// `c₁ = m₀`, `c₂ = 3 − 2m₀ − m₁`, `c₃ = m₀ + m₁ − 2`. Its error is `O(Δu⁴)` where `p′` stays
/// away from zero (OpenSim also starts its Newton solve from an interpolant of `u(x)`,
/// `SegmentedQuinticBezierToolkit::calcU` with `calcNumIntBezierYfcnX`'s spline).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Inverse {
    /// `p(u_k)`, `k = 0 … TABLE_INTERVALS`.
    knots: [f64; TABLE_INTERVALS + 1],
    /// Per interval `[1/(p_{k+1} − p_k), c₁, c₂, c₃]` (`0` for an empty interval).
    cubic: [[f64; 4]; TABLE_INTERVALS],
    /// The residual test's resolution `RESIDUAL_EPS · ε · max(|p₀|, |p₅|)`.
    resolution: f64,
}

impl Inverse {
    /// The table of the quintic with control values `p`.
    fn new(p: &[f64; 6]) -> Self {
        let w = 1.0 / TABLE_INTERVALS as f64;
        let knots: [f64; TABLE_INTERVALS + 1] = std::array::from_fn(|k| match k {
            0 => p[0],
            TABLE_INTERVALS => p[5],
            _ => dot6(&basis(k as f64 * w).value, p),
        });
        let slopes: [f64; TABLE_INTERVALS + 1] = std::array::from_fn(|k| dot_du(&basis(k as f64 * w).slope, p));
        let cubic = std::array::from_fn(|k| {
            let span = knots[k + 1] - knots[k];
            if span.is_nan() || span <= 0.0 {
                return [0.0; 4];
            }
            let m = |d: f64| if d > 0.0 { (span / (w * d)).min(HERMITE_MAX_SLOPE) } else { HERMITE_MAX_SLOPE };
            let (m0, m1) = (m(slopes[k]), m(slopes[k + 1]));
            [1.0 / span, m0, 3.0 - 2.0 * m0 - m1, m0 + m1 - 2.0]
        });
        Inverse { knots, cubic, resolution: RESIDUAL_EPS * f64::EPSILON * p[0].abs().max(p[5].abs()) }
    }

    /// The first estimate of `u` where the quintic is `target`, on the table's interval `k`.
    #[inline]
    fn initial_u(&self, k: usize, target: f64) -> f64 {
        let w = 1.0 / TABLE_INTERVALS as f64;
        let [r, c1, c2, c3] = self.cubic[k];
        let t = ((target - self.knots[k]) * r).clamp(0.0, 1.0);
        (k as f64 + (t * (c1 + t * (c2 + t * c3))).clamp(0.0, 1.0)) * w
    }
}

/// Binomial coefficients C(5, i).
const B5: [f64; 6] = [1.0, 5.0, 10.0, 10.0, 5.0, 1.0];
/// Binomial coefficients C(4, i).
const B4: [f64; 5] = [1.0, 4.0, 6.0, 4.0, 1.0];
/// Binomial coefficients C(3, i).
const B3: [f64; 4] = [1.0, 3.0, 3.0, 1.0];

/// `[1, x, x², x³, x⁴, x⁵]`.
#[inline]
fn powers(x: f64) -> [f64; 6] {
    let x2 = x * x;
    let x3 = x2 * x;
    [1.0, x, x2, x3, x2 * x2, x3 * x2]
}

/// The Bernstein polynomials at one `u`, from one set of powers: `C(5,i) uⁱ (1−u)^{5−i}` (the
/// value's weights, [`dot6`]), `C(4,i) uⁱ (1−u)^{4−i}` (the slope's, [`dot_du`]) and
/// `C(3,i) uⁱ (1−u)^{3−i}` (the second derivative's, [`dot_d2`]).
#[derive(Clone, Copy, Debug)]
struct Basis {
    value: [f64; 6],
    slope: [f64; 5],
    curvature: [f64; 4],
}

/// [`Basis`] at `u`.
#[inline]
fn basis(u: f64) -> Basis {
    let (up, vp) = (powers(u), powers(1.0 - u));
    Basis {
        value: std::array::from_fn(|i| B5[i] * up[i] * vp[5 - i]),
        slope: std::array::from_fn(|i| B4[i] * up[i] * vp[4 - i]),
        curvature: std::array::from_fn(|i| B3[i] * up[i] * vp[3 - i]),
    }
}

/// The quintic with control values `p` at the `u` of the weights `w`,
/// `Σ C(5,i) (1−u)^{5−i} uⁱ p_i` (summed in pairs: a shorter chain of dependent additions).
#[inline]
fn dot6(w: &[f64; 6], p: &[f64; 6]) -> f64 {
    (w[0] * p[0] + w[1] * p[1]) + (w[2] * p[2] + w[3] * p[3]) + (w[4] * p[4] + w[5] * p[5])
}

/// Its `d/du` at the `u` of the slope weights `w`: `5 Σ C(4,i) (1−u)^{4−i} uⁱ (p_{i+1} − p_i)`.
#[inline]
fn dot_du(w: &[f64; 5], p: &[f64; 6]) -> f64 {
    let t: [f64; 5] = std::array::from_fn(|i| w[i] * (p[i + 1] - p[i]));
    5.0 * (((t[0] + t[1]) + (t[2] + t[3])) + t[4])
}

/// Its `d²/du²` at the `u` of the curvature weights `w`:
/// `20 Σ C(3,i) (1−u)^{3−i} uⁱ (p_{i+2} − 2p_{i+1} + p_i)`.
#[inline]
fn dot_d2(w: &[f64; 4], p: &[f64; 6]) -> f64 {
    let t: [f64; 4] = std::array::from_fn(|i| w[i] * (p[i + 2] - 2.0 * p[i + 1] + p[i]));
    20.0 * ((t[0] + t[1]) + (t[2] + t[3]))
}

/// The Bernstein basis at the `u ∈ [0, 1]` where the non-decreasing quintic with control
/// values `p` (its table `inv`) equals `target` (clamped to the segment's range): Newton's
/// method kept inside a shrinking bracket, with a bisection step whenever Newton would leave
/// it, started in the table's interval holding the target at the Hermite estimate
/// ([`Inverse`]). It ends when the value is the target to the quintic's resolution `r`
/// ([`RESIDUAL_EPS`]), when Newton's step is round-off, or after a Newton step `s` whose end
/// needs no test: Newton cancels the residual's linear term, so
/// `x(u + s) − target = x″(u) s²/2 + O(s³)`, and `|x″| s² ≤ r` with `|s| ≤` [`STEP_ACCEPT`]
/// keeps it within `r`.
fn solve_u(p: &[f64; 6], inv: &Inverse, target: f64) -> Basis {
    if target <= p[0] {
        return basis(0.0);
    }
    if target >= p[5] {
        return basis(1.0);
    }
    // The interval k with knots[k] ≤ target < knots[k + 1] (the quintic is non-decreasing).
    let k = inv.knots[1..TABLE_INTERVALS].partition_point(|&v| v <= target);
    let w = 1.0 / TABLE_INTERVALS as f64;
    newton_u(p, target, (k as f64 * w, (k + 1) as f64 * w), inv.initial_u(k, target), inv.resolution)
}

/// The Newton iteration of [`solve_u`] from `u` in the bracket `(lo, hi)`, with resolution `r`.
fn newton_u(p: &[f64; 6], target: f64, (mut lo, mut hi): (f64, f64), mut u: f64, r: f64) -> Basis {
    for _ in 0..MAX_ITER {
        let b = basis(u);
        let f = dot6(&b.value, p) - target;
        if f.abs() <= r {
            return b;
        }
        if f < 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let newton = u - f / dot_du(&b.slope, p);
        let s = newton - u;
        if s.abs() <= 4.0 * f64::EPSILON {
            // Newton's step is round-off: `u` is the inverse (a bisection step from here would
            // only walk back to it).
            return b;
        }
        if newton > lo && newton < hi {
            if s.abs() <= STEP_ACCEPT && dot_d2(&b.curvature, p).abs() * s * s <= r {
                return basis(newton);
            }
            u = newton;
        } else {
            u = 0.5 * (lo + hi);
        }
        if hi - lo <= 4.0 * f64::EPSILON {
            break;
        }
    }
    basis(u)
}

impl QuinticBezier {
    /// The segment with control points `(x_i, y_i)` (x and y non-decreasing along it).
    pub(crate) fn from_points(x: [f64; 6], y: [f64; 6]) -> Self {
        QuinticBezier { x, y, x_inverse: Inverse::new(&x), y_inverse: Inverse::new(&y) }
    }

    /// The corner segment from `(x0, y0)` with slope `dydx0` to `(x1, y1)` with slope `dydx1`
    /// and corner parameter `c` (already scaled, see [`scale_curviness`]); OpenSim's
    /// `SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints`.
    ///
    /// Errors when the two tangents do not form a C-shaped corner (the intersection must be
    /// nearer to each end than the ends are to each other), as OpenSim does.
    pub(crate) fn corner(x0: f64, y0: f64, dydx0: f64, x1: f64, y1: f64, dydx1: f64, c: f64) -> Result<Self, String> {
        let xc = if (dydx0 - dydx1).abs() > ROOT_EPS {
            (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
        } else {
            0.5 * (x1 + x0)
        };
        let yc = (xc - x1) * dydx1 + y1;
        let a = (xc - x0).powi(2) + (yc - y0).powi(2);
        let b = (xc - x1).powi(2) + (yc - y1).powi(2);
        let d = (x1 - x0).powi(2) + (y1 - y0).powi(2);
        if !(d > a && d > b) {
            return Err(format!("the tangents at ({x0}, {y0}) and ({x1}, {y1}) do not form a C-shaped corner"));
        }
        let (mx0, my0) = (x0 + c * (xc - x0), y0 + c * (yc - y0));
        let (mx1, my1) = (x1 + c * (xc - x1), y1 + c * (yc - y1));
        Ok(QuinticBezier::from_points([x0, mx0, mx0, mx1, mx1, x1], [y0, my0, my0, my1, my1, y1]))
    }

    /// `(y, dy/dx)` at the point of the segment whose abscissa is `x` (within the segment):
    /// `dy/dx = y′(u)/x′(u)`.
    fn value_slope(&self, x: f64) -> (f64, f64) {
        let b = solve_u(&self.x, &self.x_inverse, x);
        (dot6(&b.value, &self.y), dot_du(&b.slope, &self.y) / dot_du(&b.slope, &self.x))
    }

    /// `y` at the point of the segment whose abscissa is `x` (within the segment).
    fn value(&self, x: f64) -> f64 {
        dot6(&solve_u(&self.x, &self.x_inverse, x).value, &self.y)
    }

    /// The abscissa of the point whose ordinate is `y` (y non-decreasing along the segment).
    fn x_at_y(&self, y: f64) -> f64 {
        dot6(&solve_u(&self.y, &self.y_inverse, y).value, &self.x)
    }

    /// The abscissa of the point where `a y + k x = z` (`a ≥ 0`, `k > 0`; x and y
    /// non-decreasing along the segment, so the combination is too): the combination is the
    /// quintic with control values `a yᵢ + k xᵢ`, inverted as [`solve_u`] inverts a coordinate,
    /// from the chord on the table interval holding `z` (the tables' combination).
    fn x_where_combination(&self, a: f64, k: f64, z: f64) -> f64 {
        let p: [f64; 6] = std::array::from_fn(|i| a * self.y[i] + k * self.x[i]);
        if z <= p[0] {
            return self.x[0];
        }
        if z >= p[5] {
            return self.x[5];
        }
        let knot = |j: usize| a * self.y_inverse.knots[j] + k * self.x_inverse.knots[j];
        // knot(lo) ≤ z < knot(hi), halved down to one interval.
        let (mut lo, mut hi) = (0, TABLE_INTERVALS);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if knot(mid) <= z {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let w = 1.0 / TABLE_INTERVALS as f64;
        let (k0, k1) = (knot(lo), knot(hi));
        let t = if k1 > k0 { ((z - k0) / (k1 - k0)).clamp(0.0, 1.0) } else { 0.5 };
        let r = RESIDUAL_EPS * f64::EPSILON * p[0].abs().max(p[5].abs());
        let b = newton_u(&p, z, (lo as f64 * w, hi as f64 * w), (lo as f64 + t) * w, r);
        dot6(&b.value, &self.x)
    }
}

/// A C¹ curve of `N` quintic Bézier segments joined end to end, continued linearly beyond
/// its domain `[x_start, x_end]` with its end slopes (OpenSim's `SmoothSegmentedFunction`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SegmentedCurve<const N: usize> {
    /// The segments, in increasing x.
    pub segments: [QuinticBezier; N],
    /// Left end of the domain and the value and slope there.
    pub start: (f64, f64, f64),
    /// Right end of the domain and the value and slope there.
    pub end: (f64, f64, f64),
}

impl<const N: usize> SegmentedCurve<N> {
    /// A curve from its segments; its ends and end slopes are given as OpenSim gives them
    /// (`(x, y, dy/dx)` at the start and at the end).
    pub fn new(segments: [QuinticBezier; N], start: (f64, f64, f64), end: (f64, f64, f64)) -> Self {
        SegmentedCurve { segments, start, end }
    }

    /// The segment whose x range contains `x` (the last one for `x` at or beyond its end).
    fn segment(&self, x: f64) -> &QuinticBezier {
        self.segments.iter().find(|s| x <= s.x[5]).unwrap_or(&self.segments[N - 1])
    }

    /// `(y, dy/dx)` at `x`.
    pub(crate) fn value_slope(&self, x: f64) -> (f64, f64) {
        let (x0, y0, s0) = self.start;
        let (x1, y1, s1) = self.end;
        if x < x0 {
            (linear(y0, s0, x - x0), s0)
        } else if x > x1 {
            (linear(y1, s1, x - x1), s1)
        } else {
            self.segment(x).value_slope(x)
        }
    }

    /// `y(x)`.
    pub fn value(&self, x: f64) -> f64 {
        let (x0, y0, s0) = self.start;
        let (x1, y1, s1) = self.end;
        if x < x0 {
            linear(y0, s0, x - x0)
        } else if x > x1 {
            linear(y1, s1, x - x1)
        } else {
            self.segment(x).value(x)
        }
    }

    /// `dy/dx` at `x`.
    pub fn slope(&self, x: f64) -> f64 {
        self.value_slope(x).1
    }

    /// The `x` at which the curve equals `y`, for a curve whose y is non-decreasing.
    /// Beyond the ends the linear continuation is inverted; where an end slope is zero (the
    /// continuation is flat and no `x` reaches `y`) the end's `x` is returned.
    pub(crate) fn solve_x(&self, y: f64) -> f64 {
        let (x0, y0, s0) = self.start;
        let (x1, y1, s1) = self.end;
        if y < y0 {
            if s0 > 0.0 {
                x0 + (y - y0) / s0
            } else {
                x0
            }
        } else if y > y1 {
            if s1 > 0.0 {
                x1 + (y - y1) / s1
            } else {
                x1
            }
        } else {
            let seg = self.segments.iter().find(|s| y <= s.y[5]).unwrap_or(&self.segments[N - 1]);
            seg.x_at_y(y)
        }
    }
}

impl<const N: usize> SegmentedCurve<N> {
    /// The `x` at which `a y(x) + k x = z`, for a curve whose x and y are non-decreasing, with
    /// `a ≥ 0` and `k > 0` finite: the one root of a strictly increasing function (slope at
    /// least `k`). Beyond the ends the linear continuation `y = y_e + s_e (x − x_e)` gives it in
    /// closed form, `x = x_e − (a y_e + k x_e − z)/(a s_e + k)`; inside, the segment where the
    /// combination reaches `z` is inverted once ([`QuinticBezier`]'s combination).
    pub(crate) fn solve_combination(&self, a: f64, k: f64, z: f64) -> f64 {
        let (x0, y0, s0) = self.start;
        let (x1, y1, s1) = self.end;
        let h0 = a * y0 + k * x0 - z;
        if h0 >= 0.0 {
            return x0 - h0 / (a * s0 + k);
        }
        let h1 = a * y1 + k * x1 - z;
        if h1 <= 0.0 {
            return x1 - h1 / (a * s1 + k);
        }
        let seg = self.segments.iter().find(|s| a * s.y[5] + k * s.x[5] >= z).unwrap_or(&self.segments[N - 1]);
        seg.x_where_combination(a, k, z)
    }
}

/// `y0 + s·dx`, with a flat continuation staying exactly flat (no `0·∞`).
fn linear(y0: f64, s: f64, dx: f64) -> f64 {
    if s == 0.0 {
        y0
    } else {
        y0 + s * dx
    }
}
