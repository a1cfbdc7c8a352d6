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

/// One quintic Bézier segment: six control points, and `x(u)`, `y(u)` tabulated at
/// `u = k/TABLE_INTERVALS` for the start of each inversion (the Newton solve of `u(x)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct QuinticBezier {
    /// x coordinates of the control points.
    pub x: [f64; 6],
    /// y coordinates of the control points.
    pub y: [f64; 6],
    x_table: Table,
    y_table: Table,
}

/// Intervals of the table that starts an inversion `u(x)`: Newton then starts inside an
/// interval of width `1/16` at the chord's estimate, a few iterations from round-off.
const TABLE_INTERVALS: usize = 16;

/// A quintic's values at `u = k/TABLE_INTERVALS`, `k = 0 … TABLE_INTERVALS`.
type Table = [f64; TABLE_INTERVALS + 1];

/// A `u` whose value is within this many `ε` (times the segment's largest end value) of the
/// target is the inverse: the quintic's own evaluation is no more accurate, so where it is
/// flat (a toe region starting with zero slope) Newton's last, linearly converging, steps
/// would only move `u` within what its value cannot tell apart.
const RESIDUAL_EPS: f64 = 2.0;

/// The values of the quintic with control values `p` at the table's `u`.
fn table(p: &[f64; 6]) -> Table {
    std::array::from_fn(|k| {
        if k == 0 {
            p[0]
        } else if k == TABLE_INTERVALS {
            p[5]
        } else {
            bernstein(p, k as f64 / TABLE_INTERVALS as f64)
        }
    })
}

/// Binomial coefficients C(5, i).
const B5: [f64; 6] = [1.0, 5.0, 10.0, 10.0, 5.0, 1.0];
/// Binomial coefficients C(4, i).
const B4: [f64; 5] = [1.0, 4.0, 6.0, 4.0, 1.0];

/// `[1, x, x², x³, x⁴, x⁵]`.
#[inline]
fn powers(x: f64) -> [f64; 6] {
    let x2 = x * x;
    let x3 = x2 * x;
    [1.0, x, x2, x3, x2 * x2, x3 * x2]
}

/// Bernstein form of a quintic with control values `p` at `u`.
#[inline]
fn bernstein(p: &[f64; 6], u: f64) -> f64 {
    let (up, vp) = (powers(u), powers(1.0 - u));
    (0..6).map(|i| B5[i] * up[i] * vp[5 - i] * p[i]).sum()
}

/// `d/du` of [`bernstein`]: `5 Σ C(4,i) (1−u)^{4−i} uⁱ (p_{i+1} − p_i)`.
#[inline]
fn bernstein_du(p: &[f64; 6], u: f64) -> f64 {
    let (up, vp) = (powers(u), powers(1.0 - u));
    5.0 * (0..5).map(|i| B4[i] * up[i] * vp[4 - i] * (p[i + 1] - p[i])).sum::<f64>()
}

/// The `u ∈ [0, 1]` at which the non-decreasing quintic with control values `p` (tabulated in
/// `tab`, [`table`]) equals `target` (clamped to the segment's range): Newton's method kept
/// inside a shrinking bracket, with a bisection step whenever Newton would leave it, started
/// in the table's interval holding the target at the chord's estimate, and ended when the
/// value is the target to the quintic's resolution ([`RESIDUAL_EPS`]) or the step is round-off.
fn solve_u(p: &[f64; 6], tab: &Table, target: f64) -> f64 {
    if target <= p[0] {
        return 0.0;
    }
    if target >= p[5] {
        return 1.0;
    }
    // The interval k with tab[k] ≤ target < tab[k + 1] (the quintic is non-decreasing).
    let k = tab[1..TABLE_INTERVALS].partition_point(|&v| v <= target);
    let w = 1.0 / TABLE_INTERVALS as f64;
    let (mut lo, mut hi) = (k as f64 * w, (k + 1) as f64 * w);
    let span = tab[k + 1] - tab[k];
    let mut u = if span > 0.0 { lo + w * ((target - tab[k]) / span).clamp(0.0, 1.0) } else { 0.5 * (lo + hi) };
    let resolution = RESIDUAL_EPS * f64::EPSILON * p[0].abs().max(p[5].abs());
    for _ in 0..MAX_ITER {
        let f = bernstein(p, u) - target;
        if f.abs() <= resolution {
            return u;
        }
        if f < 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let mut next = u - f / bernstein_du(p, u);
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        let step = (next - u).abs();
        u = next;
        if step <= 4.0 * f64::EPSILON || hi - lo <= 4.0 * f64::EPSILON {
            break;
        }
    }
    u
}

impl QuinticBezier {
    /// The segment with control points `(x_i, y_i)` (x and y non-decreasing along it).
    pub(crate) fn from_points(x: [f64; 6], y: [f64; 6]) -> Self {
        QuinticBezier { x, y, x_table: table(&x), y_table: table(&y) }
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

    /// `(y, dy/dx)` at the point of the segment whose abscissa is `x` (within the segment).
    fn value_slope(&self, x: f64) -> (f64, f64) {
        let u = solve_u(&self.x, &self.x_table, x);
        (bernstein(&self.y, u), bernstein_du(&self.y, u) / bernstein_du(&self.x, u))
    }

    /// The abscissa of the point whose ordinate is `y` (y non-decreasing along the segment).
    fn x_at_y(&self, y: f64) -> f64 {
        bernstein(&self.x, solve_u(&self.y, &self.y_table, y))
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
        self.value_slope(x).0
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

/// `y0 + s·dx`, with a flat continuation staying exactly flat (no `0·∞`).
fn linear(y0: f64, s: f64, dx: f64) -> f64 {
    if s == 0.0 {
        y0
    } else {
        y0 + s * dx
    }
}
