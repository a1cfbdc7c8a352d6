//! Functions of one coordinate, `θ = f(q)`, with exact derivatives up to third order.
//!
//! A joint driven by a function moves by `θ = f(q_c)` for its coordinate `q_c`, so
//! `θ̇ = f′ q̇`, `θ̈ = f′ q̈ + f″ q̇²`; on dual numbers (time derivatives of these) `f‴`
//! enters too. Every kind here therefore returns `[f, f′, f″, f‴]` exactly (no finite
//! differences). The kinds are those of OpenSim's `TransformAxis`, `MovingPathPoint` and
//! `CoordinateCouplerConstraint` functions:
//!
//! * `LinearFunction` (`slope · x + intercept`), `Constant`, `PolynomialFunction`
//!   (coefficients from the highest power down), `MultiplierFunction` (`scale · g(x)`);
//! * `SimmSpline`: the cubic spline of Forsythe, Malcolm & Moler (*Computer Methods for
//!   Mathematical Computations*, 1977), whose end conditions match the third derivative of
//!   the cubic through the first (last) four points, extrapolated linearly with the end
//!   slope outside the knots (as OpenSim and SIMM do);
//! * `NaturalCubicSpline`: zero second derivative at both ends, extrapolated linearly (OpenSim
//!   4.6 reads its own `NaturalCubicSpline` element as a `SimmSpline`, so the importer maps it
//!   there);
//! * `PiecewiseLinearFunction`: straight segments between the knots, slopes
//!   `b_k = (y_{k+1} − y_k) / max(10⁻⁷, x_{k+1} − x_k)`, extrapolated with the end segments'
//!   slopes, `f″ = f‴ = 0` (OpenSim's `PiecewiseLinearFunction`, including the segment its
//!   bisection picks at an interior knot);
//! * composition `outer(inner(x))`, used when a joint axis is a function of a coordinate
//!   that is itself coupled to another one.

use crate::math::Scalar;
use serde::{Deserialize, Serialize};

/// A function of one coordinate as written in problem files (`joints[].function`,
/// moving path points, coupled coordinates).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum FunctionSpec {
    /// `slope · x + intercept`.
    Linear {
        /// Slope.
        slope: f64,
        /// Value at 0.
        #[serde(default)]
        intercept: f64,
    },
    /// A constant value.
    Constant {
        /// The value.
        value: f64,
    },
    /// OpenSim's `SimmSpline` through the knots `(x, y)` (x strictly increasing, ≥ 2 knots).
    SimmSpline {
        /// Knot abscissae.
        x: Vec<f64>,
        /// Knot values.
        y: Vec<f64>,
    },
    /// OpenSim's `NaturalCubicSpline` through the knots `(x, y)`.
    NaturalCubicSpline {
        /// Knot abscissae.
        x: Vec<f64>,
        /// Knot values.
        y: Vec<f64>,
    },
    /// OpenSim's `PiecewiseLinearFunction` through the knots `(x, y)` (x strictly increasing,
    /// ≥ 2 knots).
    PiecewiseLinear {
        /// Knot abscissae.
        x: Vec<f64>,
        /// Knot values.
        y: Vec<f64>,
    },
    /// `Σ_k coefficients[k] x^(N−1−k)`: highest power first (OpenSim's order).
    Polynomial {
        /// Coefficients, highest power first.
        coefficients: Vec<f64>,
    },
    /// `scale · function(x)` (OpenSim's `MultiplierFunction`).
    Multiplier {
        /// Factor.
        scale: f64,
        /// The scaled function.
        function: Box<FunctionSpec>,
    },
}

/// Cubic pieces `y_k + b_k dx + c_k dx² + d_k dx³`, `dx = x − x_k` on `[x_k, x_{k+1}]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// A validated function with its precomputed coefficients.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum CoordinateFunction {
    /// `f(x) = x`.
    #[default]
    Identity,
    /// `slope · x + intercept`.
    Linear {
        /// Slope.
        slope: f64,
        /// Value at 0.
        intercept: f64,
    },
    /// A constant.
    Constant(f64),
    /// A cubic spline (either kind).
    Spline(CubicSpline),
    /// Straight segments between knots.
    PiecewiseLinear(PiecewiseLinear),
    /// Polynomial, highest power first.
    Polynomial(Vec<f64>),
    /// `scale · inner(x)`.
    Scaled {
        /// Factor.
        scale: f64,
        /// The scaled function.
        inner: Box<CoordinateFunction>,
    },
    /// `outer(inner(x))`.
    Compose {
        /// Applied second.
        outer: Box<CoordinateFunction>,
        /// Applied first.
        inner: Box<CoordinateFunction>,
    },
}

fn check_knots(x: &[f64], y: &[f64]) -> Result<(), String> {
    if x.len() != y.len() {
        return Err(format!("has {} x values and {} y values", x.len(), y.len()));
    }
    if x.len() < 2 {
        return Err("needs at least two knots".into());
    }
    if let Some(v) = x.iter().chain(y).find(|v| !v.is_finite()) {
        return Err(format!("knots must be finite numbers, got {v}"));
    }
    if let Some(k) = (1..x.len()).find(|&k| x[k] <= x[k - 1]) {
        return Err(format!("x must be strictly increasing (x[{}] = {} ≥ x[{k}] = {})", k - 1, x[k - 1], x[k]));
    }
    Ok(())
}

/// Knots `(x_k, y_k)` joined by straight segments of slopes `b_k` (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct PiecewiseLinear {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
}

/// Smallest knot spacing OpenSim divides by in `PiecewiseLinearFunction` and `SimmSpline`
/// (SIMM's `TINY_NUMBER`).
const TINY_KNOT_SPACING: f64 = 1e-7;

/// Within this distance of an end knot OpenSim returns the end value (SIMM's
/// `ROUNDOFF_ERROR`).
const KNOT_ROUNDOFF: f64 = 2e-13;

/// The segment `k` with `x_k ≤ t ≤ x_{k+1}` as SIMM's bisection finds it (`t` inside the
/// knots): at an interior knot it may be either neighbour, as in OpenSim.
fn simm_segment(x: &[f64], t: f64) -> usize {
    let (mut i, mut j) = (0usize, x.len());
    loop {
        let k = (i + j) / 2;
        if t < x[k] {
            j = k;
        } else if k + 1 < x.len() && t > x[k + 1] {
            i = k;
        } else {
            return k.min(x.len() - 2);
        }
    }
}

impl PiecewiseLinear {
    /// Knots checked by the caller.
    fn new(x: &[f64], y: &[f64]) -> PiecewiseLinear {
        let n = x.len();
        let mut b: Vec<f64> =
            (0..n - 1).map(|k| (y[k + 1] - y[k]) / (x[k + 1] - x[k]).max(TINY_KNOT_SPACING)).collect();
        b.push(b[n - 2]);
        PiecewiseLinear { x: x.to_vec(), y: y.to_vec(), b }
    }

    /// `[f, f′, 0, 0]` at `t`.
    fn derivs(&self, t: f64) -> [f64; 4] {
        let n = self.x.len();
        let (x0, xn) = (self.x[0], self.x[n - 1]);
        if (t - x0).abs() <= KNOT_ROUNDOFF {
            return [self.y[0], self.b[0], 0.0, 0.0];
        }
        if (t - xn).abs() <= KNOT_ROUNDOFF {
            return [self.y[n - 1], self.b[n - 1], 0.0, 0.0];
        }
        if t < x0 {
            return [self.y[0] + (t - x0) * self.b[0], self.b[0], 0.0, 0.0];
        }
        if t > xn {
            return [self.y[n - 1] + (t - xn) * self.b[n - 1], self.b[n - 1], 0.0, 0.0];
        }
        let k = simm_segment(&self.x, t);
        [self.y[k] + (t - self.x[k]) * self.b[k], self.b[k], 0.0, 0.0]
    }
}

impl CubicSpline {
    /// The Forsythe–Malcolm–Moler spline (OpenSim `SimmSpline`). Knots checked by the caller.
    fn fmm(x: &[f64], y: &[f64]) -> CubicSpline {
        let n = x.len();
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        if n == 2 {
            let s = (y[1] - y[0]) / (x[1] - x[0]);
            return CubicSpline { x: x.to_vec(), y: y.to_vec(), b: vec![s, s], c, d };
        }
        // h_k = x_{k+1} − x_k in d, diagonal in b, right-hand side in c (second divided
        // differences), unknowns σ_k = s″(x_k)/6 end up in c.
        d[0] = x[1] - x[0];
        c[1] = (y[1] - y[0]) / d[0];
        for i in 1..n - 1 {
            d[i] = x[i + 1] - x[i];
            b[i] = 2.0 * (d[i - 1] + d[i]);
            c[i + 1] = (y[i + 1] - y[i]) / d[i];
            c[i] = c[i + 1] - c[i];
        }
        // End conditions: the third derivative at each end equals that of the cubic through
        // the four nearest knots (third divided differences); a parabola for n = 3.
        b[0] = -d[0];
        b[n - 1] = -d[n - 2];
        c[0] = 0.0;
        c[n - 1] = 0.0;
        if n > 3 {
            let c0 = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
            let cn = c[n - 2] / (x[n - 1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4]);
            c[0] = c0 * d[0] * d[0] / (x[3] - x[0]);
            c[n - 1] = -cn * d[n - 2] * d[n - 2] / (x[n - 1] - x[n - 4]);
        }
        // Tridiagonal solve (forward elimination, back substitution).
        for i in 1..n {
            let t = d[i - 1] / b[i - 1];
            b[i] -= t * d[i - 1];
            c[i] -= t * c[i - 1];
        }
        c[n - 1] /= b[n - 1];
        for i in (0..n - 1).rev() {
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
        }
        // Polynomial coefficients.
        b[n - 1] = (y[n - 1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[n - 1]);
        for i in 0..n - 1 {
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
            d[i] = (c[i + 1] - c[i]) / d[i];
            c[i] *= 3.0;
        }
        c[n - 1] *= 3.0;
        d[n - 1] = d[n - 2];
        CubicSpline { x: x.to_vec(), y: y.to_vec(), b, c, d }
    }

    /// The natural cubic spline (zero second derivative at both ends).
    fn natural(x: &[f64], y: &[f64]) -> CubicSpline {
        let n = x.len();
        let h: Vec<f64> = (0..n - 1).map(|k| x[k + 1] - x[k]).collect();
        // Second derivatives m_k: m_0 = m_{n−1} = 0, tridiagonal system inside.
        let mut m = vec![0.0; n];
        if n > 2 {
            let k = n - 2;
            let (mut diag, mut rhs) = (vec![0.0; k], vec![0.0; k]);
            for i in 0..k {
                diag[i] = 2.0 * (h[i] + h[i + 1]);
                rhs[i] = 6.0 * ((y[i + 2] - y[i + 1]) / h[i + 1] - (y[i + 1] - y[i]) / h[i]);
            }
            for i in 1..k {
                let t = h[i] / diag[i - 1];
                diag[i] -= t * h[i];
                rhs[i] -= t * rhs[i - 1];
            }
            m[k] = rhs[k - 1] / diag[k - 1];
            for i in (0..k - 1).rev() {
                m[i + 1] = (rhs[i] - h[i + 1] * m[i + 2]) / diag[i];
            }
        }
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for i in 0..n - 1 {
            b[i] = (y[i + 1] - y[i]) / h[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0;
            c[i] = m[i] / 2.0;
            d[i] = (m[i + 1] - m[i]) / (6.0 * h[i]);
        }
        let hl = h[n - 2];
        b[n - 1] = b[n - 2] + 2.0 * c[n - 2] * hl + 3.0 * d[n - 2] * hl * hl;
        CubicSpline { x: x.to_vec(), y: y.to_vec(), b, c, d }
    }

    /// `[s, s′, s″, s‴]` at `t`; linear extrapolation with the end slope outside the knots.
    fn derivs(&self, t: f64) -> [f64; 4] {
        let n = self.x.len();
        if t < self.x[0] {
            return [self.y[0] + (t - self.x[0]) * self.b[0], self.b[0], 0.0, 0.0];
        }
        if t > self.x[n - 1] {
            return [self.y[n - 1] + (t - self.x[n - 1]) * self.b[n - 1], self.b[n - 1], 0.0, 0.0];
        }
        // The piece containing t (binary search; the last knot belongs to the last piece).
        let k = match self.x.binary_search_by(|v| v.partial_cmp(&t).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i - 1,
        };
        let dx = t - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        [self.y[k] + dx * (b + dx * (c + dx * d)), b + dx * (2.0 * c + 3.0 * dx * d), 2.0 * c + 6.0 * dx * d, 6.0 * d]
    }
}

impl CoordinateFunction {
    /// Validate a spec and precompute its coefficients; the error says what is wrong.
    pub(crate) fn from_spec(spec: &FunctionSpec) -> Result<CoordinateFunction, String> {
        let finite = |what: &str, v: f64| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("{what} must be a finite number, got {v}"))
            }
        };
        Ok(match spec {
            FunctionSpec::Linear { slope, intercept } => CoordinateFunction::Linear {
                slope: finite("slope", *slope)?,
                intercept: finite("intercept", *intercept)?,
            },
            FunctionSpec::Constant { value } => CoordinateFunction::Constant(finite("value", *value)?),
            FunctionSpec::SimmSpline { x, y } => {
                check_knots(x, y)?;
                CoordinateFunction::Spline(CubicSpline::fmm(x, y))
            }
            FunctionSpec::NaturalCubicSpline { x, y } => {
                check_knots(x, y)?;
                CoordinateFunction::Spline(CubicSpline::natural(x, y))
            }
            FunctionSpec::PiecewiseLinear { x, y } => {
                check_knots(x, y)?;
                CoordinateFunction::PiecewiseLinear(PiecewiseLinear::new(x, y))
            }
            FunctionSpec::Polynomial { coefficients } => {
                if coefficients.is_empty() {
                    return Err("a polynomial needs at least one coefficient".into());
                }
                for c in coefficients {
                    finite("coefficients", *c)?;
                }
                CoordinateFunction::Polynomial(coefficients.clone())
            }
            FunctionSpec::Multiplier { scale, function } => {
                // A chain of multipliers is one factor (read without recursion).
                let mut factor = finite("scale", *scale)?;
                let mut inner = function.as_ref();
                while let FunctionSpec::Multiplier { scale, function } = inner {
                    factor *= finite("scale", *scale)?;
                    inner = function.as_ref();
                }
                CoordinateFunction::Scaled { scale: factor, inner: Box::new(CoordinateFunction::from_spec(inner)?) }
            }
        })
    }

    /// `outer ∘ inner`, simplified when either is the identity.
    pub(crate) fn compose(outer: CoordinateFunction, inner: CoordinateFunction) -> CoordinateFunction {
        match (outer, inner) {
            (CoordinateFunction::Identity, i) => i,
            (o, CoordinateFunction::Identity) => o,
            (o, i) => CoordinateFunction::Compose { outer: Box::new(o), inner: Box::new(i) },
        }
    }

    /// Whether `f(x) = ±x + c` as a linear function (the identity included): what makes an
    /// axis a pure rotation or translation of its coordinate in OpenSim's motion types
    /// ([`crate::model::MotionType::classify`]). A scaled or polynomial form of the same line
    /// does not count, as in OpenSim, which looks at the function's class.
    pub(crate) fn is_unit_slope_linear(&self) -> bool {
        match self {
            CoordinateFunction::Identity => true,
            CoordinateFunction::Linear { slope, .. } => *slope == 1.0 || *slope == -1.0,
            _ => false,
        }
    }

    /// The value if the function is constant.
    pub(crate) fn constant_value(&self) -> Option<f64> {
        match self {
            CoordinateFunction::Constant(v) => Some(*v),
            CoordinateFunction::Linear { slope, intercept } if *slope == 0.0 => Some(*intercept),
            CoordinateFunction::Polynomial(c) if c.len() == 1 => Some(c[0]),
            CoordinateFunction::Scaled { scale, inner } => inner.constant_value().map(|v| v * scale),
            CoordinateFunction::Compose { outer, .. } => outer.constant_value(),
            _ => None,
        }
    }

    /// `f(x)`.
    pub fn value(&self, x: f64) -> f64 {
        self.derivs(x)[0]
    }

    /// `[f, f′, f″, f‴]` at `x`.
    pub(crate) fn derivs(&self, x: f64) -> [f64; 4] {
        match self {
            CoordinateFunction::Identity => [x, 1.0, 0.0, 0.0],
            CoordinateFunction::Linear { slope, intercept } => [slope * x + intercept, *slope, 0.0, 0.0],
            CoordinateFunction::Constant(v) => [*v, 0.0, 0.0, 0.0],
            CoordinateFunction::Spline(s) => s.derivs(x),
            CoordinateFunction::PiecewiseLinear(p) => p.derivs(x),
            CoordinateFunction::Polynomial(c) => {
                // Horner's scheme on the value and its first three derivatives.
                let mut r = [0.0; 4];
                for &a in c {
                    // r[k] accumulates p⁽ᵏ⁾/k!.
                    r[3] = r[3] * x + r[2];
                    r[2] = r[2] * x + r[1];
                    r[1] = r[1] * x + r[0];
                    r[0] = r[0] * x + a;
                }
                [r[0], r[1], 2.0 * r[2], 6.0 * r[3]]
            }
            CoordinateFunction::Scaled { scale, inner } => inner.derivs(x).map(|v| v * scale),
            CoordinateFunction::Compose { outer, inner } => {
                let [h, h1, h2, h3] = inner.derivs(x);
                let [g, g1, g2, g3] = outer.derivs(h);
                [g, g1 * h1, g2 * h1 * h1 + g1 * h2, g3 * h1 * h1 * h1 + 3.0 * g2 * h1 * h2 + g1 * h3]
            }
        }
    }

    /// `(f, f′, f″)` at a (possibly dual) argument: on dual numbers each carries its exact
    /// derivative along the argument's tangent (using `f′`, `f″`, `f‴`).
    #[inline]
    pub fn eval<T: Scalar>(&self, x: T) -> (T, T, T) {
        if let CoordinateFunction::Identity = self {
            return (x, T::one(), T::zero());
        }
        let [f0, f1, f2, f3] = self.derivs(x.re());
        (x.lift(f0, f1), x.lift(f1, f2), x.lift(f2, f3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(f: &CoordinateFunction, x: f64) {
        let h = 1e-5;
        let d = f.derivs(x);
        let dp = f.derivs(x + h);
        let dm = f.derivs(x - h);
        for k in 0..3 {
            let fd = (dp[k] - dm[k]) / (2.0 * h);
            assert!((fd - d[k + 1]).abs() < 1e-5 * (1.0 + fd.abs()), "order {k} at {x}: {fd} vs {}", d[k + 1]);
        }
    }

    #[test]
    fn splines_interpolate_and_derivatives_are_consistent() {
        let x = vec![-2.0, -1.2, -0.5, 0.1, 0.9, 2.0];
        let y = vec![0.3, 0.1, -0.2, 0.05, 0.4, 0.2];
        for spec in [
            FunctionSpec::SimmSpline { x: x.clone(), y: y.clone() },
            FunctionSpec::NaturalCubicSpline { x: x.clone(), y: y.clone() },
        ] {
            let f = CoordinateFunction::from_spec(&spec).unwrap();
            for (a, b) in x.iter().zip(&y) {
                assert!((f.value(*a) - b).abs() < 1e-12);
            }
            for t in [-1.7, -0.8, 0.0, 0.5, 1.5] {
                fd_check(&f, t);
            }
        }
        let poly = CoordinateFunction::from_spec(&FunctionSpec::Polynomial { coefficients: vec![0.5, -1.0, 2.0, 0.3] })
            .unwrap();
        assert!((poly.value(2.0) - (0.5 * 8.0 - 4.0 + 4.0 + 0.3)).abs() < 1e-12);
        fd_check(&poly, 0.7);
        let comp = CoordinateFunction::compose(
            poly,
            CoordinateFunction::Scaled {
                scale: 0.5,
                inner: Box::new(CoordinateFunction::from_spec(&FunctionSpec::SimmSpline { x, y }).unwrap()),
            },
        );
        fd_check(&comp, 0.3);
    }
}
