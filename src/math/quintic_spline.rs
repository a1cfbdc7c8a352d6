//! The natural quintic interpolating spline through samples `(t_k, y_k)` at any strictly
//! increasing times: `C⁴` in time, so a motion has continuous position, velocity,
//! acceleration and jerk (the backstepping law needs `q⃛_d` inside `Ψ̇`).
//!
//! Of all `C²` interpolants it minimises `∫ (s‴)² dt`, which makes it the piecewise quintic
//! with the **natural end conditions** `s‴ = s⁗ = 0` at both ends. It is the spline
//! OpenSim's tools fit to coordinates (`GCVSplineSet(5, …)` with error variance 0, Woltring's
//! GCVSPL, whose smoothing parameter then goes to 1e-15: the interpolating natural spline of
//! degree 5 to round-off) and resample them with (`Storage::resample(dt, 5)`).
//!
//! ## Construction (quintic Hermite form)
//! On `[t_k, t_{k+1}]`, `h = t_{k+1} − t_k`, `τ = t − t_k`, the quintic is fixed by the value,
//! slope `d` and second derivative `s` at both ends:
//! `p(τ) = y₀ + d₀ τ + s₀ τ²/2 + c₃ τ³ + c₄ τ⁴ + c₅ τ⁵` with, for `Δ = y₁ − y₀ − d₀ h − s₀ h²/2`,
//! `E = d₁ − d₀ − s₀ h`, `F = s₁ − s₀`:
//!
//! `c₃ = 10Δ/h³ − 4E/h² + F/(2h)`, `c₄ = −15Δ/h⁴ + 7E/h³ − F/h²`, `c₅ = 6Δ/h⁵ − 3E/h⁴ + F/(2h³)`.
//!
//! Its third and fourth derivatives at the left end are `p‴ = 6c₃`, `p⁗ = 24c₄`, at the right
//! end `p‴ = 60Δ/h³ − 36E/h² + 9F/h`, `p⁗ = 360Δ/h⁴ − 192E/h³ + 36F/h²`. The `2N` unknowns
//! `(d_k, s_k)` follow from `p‴` and `p⁗` continuous at the `N − 2` inner knots and zero at both
//! ends: a banded system (three diagonals on either side) solved with partial pivoting
//! ([`super::banded::BandedLu`]). One sample gives a constant, two a line.

use super::banded::BandedLu;

/// A natural quintic interpolating spline through `(t_k, y_k)`.
#[derive(Clone, Debug, PartialEq)]
pub struct QuinticSpline {
    t: Vec<f64>,
    /// Per interval: `y₀, d₀, s₀/2, c₃, c₄, c₅` in `τ = t − t_k`.
    c: Vec<[f64; 6]>,
}

/// `(Δ, d₀, d₁, s₀, s₁)` coefficients of `p‴` and `p⁗` at the left and right end of an interval
/// of length `h`, in terms of `Δy = y₁ − y₀` and the unknowns (see the module docs).
fn end_derivatives(h: f64) -> [[f64; 5]; 4] {
    let (h2, h3, h4) = (h * h, h * h * h, h * h * h * h);
    [
        // p‴ left, p⁗ left, p‴ right, p⁗ right.
        [60.0 / h3, -36.0 / h2, -24.0 / h2, -9.0 / h, 3.0 / h],
        [-360.0 / h4, 192.0 / h3, 168.0 / h3, 36.0 / h2, -24.0 / h2],
        [60.0 / h3, -24.0 / h2, -36.0 / h2, -3.0 / h, 9.0 / h],
        [360.0 / h4, -168.0 / h3, -192.0 / h3, -24.0 / h2, 36.0 / h2],
    ]
}

impl QuinticSpline {
    /// The spline through `y` (at least one sample) sampled every `h` seconds from `t0`.
    pub fn new(t0: f64, h: f64, y: &[f64]) -> Self {
        Self::through((0..y.len()).map(|k| t0 + h * k as f64).collect(), y)
    }

    /// The spline through `y_k` at the strictly increasing times `t` (as many as `y`, at
    /// least one).
    pub fn through(t: Vec<f64>, y: &[f64]) -> Self {
        QuinticFit::new(t).spline(y)
    }

    /// First and last sample times (s).
    pub(crate) fn span(&self) -> (f64, f64) {
        (self.t[0], self.t[self.t.len() - 1])
    }

    /// Value and first three time derivatives at `t`; outside the samples the end value is
    /// held with zero derivatives.
    pub fn eval(&self, t: f64) -> [f64; 4] {
        let (a, b) = self.span();
        if t < a || t > b || self.t.len() == 1 {
            let v = self.value_at_end(t > b);
            return [v, 0.0, 0.0, 0.0];
        }
        self.eval_inside(t)
    }

    /// Value and three derivatives at `t` by the polynomial of the interval holding `t`
    /// (the first or last one outside the samples).
    pub(crate) fn eval_inside(&self, t: f64) -> [f64; 4] {
        self.eval_on(self.interval(t), t)
    }

    /// The interval [`QuinticSpline::eval_inside`] evaluates at `t`: the last `k` with
    /// `t_k ≤ t` (0 before the first sample, the last interval from the last sample on).
    pub(crate) fn interval(&self, t: f64) -> usize {
        match self.t.partition_point(|&tk| tk <= t) {
            0 => 0,
            p => (p - 1).min(self.c.len() - 1),
        }
    }

    /// [`QuinticSpline::eval`] with the interval `k` = [`QuinticSpline::interval`]`(t)` already
    /// found (splines on the same samples share it).
    pub(crate) fn eval_in(&self, k: usize, t: f64) -> [f64; 4] {
        let (a, b) = self.span();
        if t < a || t > b || self.t.len() == 1 {
            let v = self.value_at_end(t > b);
            return [v, 0.0, 0.0, 0.0];
        }
        self.eval_on(k, t)
    }

    /// Value and three derivatives at `t` by the polynomial of interval `k`.
    fn eval_on(&self, k: usize, t: f64) -> [f64; 4] {
        let [y0, d0, a2, c3, c4, c5] = self.c[k];
        let x = t - self.t[k];
        [
            y0 + x * (d0 + x * (a2 + x * (c3 + x * (c4 + x * c5)))),
            d0 + x * (2.0 * a2 + x * (3.0 * c3 + x * (4.0 * c4 + x * 5.0 * c5))),
            2.0 * a2 + x * (6.0 * c3 + x * (12.0 * c4 + x * 20.0 * c5)),
            6.0 * c3 + x * (24.0 * c4 + x * 60.0 * c5),
        ]
    }

    /// Values at `times` (sorted ascending, inside the samples' span), interval by interval:
    /// the run of times inside `[t_k, t_{k+1})` (from the last interval on, every time left)
    /// is found by a scan from the end of the run before (not a binary search, whose probes
    /// over a long grid each miss the cache), then evaluated with interval `k`'s
    /// coefficients, `O(intervals + times)`. The points of a run are independent Horner
    /// chains over the same six coefficients, which the compiler vectorises; each point's
    /// arithmetic is [`QuinticSpline::eval`]'s value, `y₀ + x(d₀ + x(s₀/2 + x(c₃ + x(c₄ +
    /// x c₅))))` with `x = t − t_k`, so the values are the same to the bit.
    pub(crate) fn values_at_sorted(&self, times: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(times.len());
        let last = self.c.len().saturating_sub(1);
        let mut rest = times;
        for (k, &[y0, d0, a2, c3, c4, c5]) in self.c.iter().enumerate() {
            if rest.is_empty() {
                break;
            }
            let n = if k < last {
                let next = self.t[k + 1];
                rest.iter().position(|&t| t >= next).unwrap_or(rest.len())
            } else {
                rest.len()
            };
            let (run, tail) = rest.split_at(n);
            let tk = self.t[k];
            out.extend(run.iter().map(|&t| {
                let x = t - tk;
                y0 + x * (d0 + x * (a2 + x * (c3 + x * (c4 + x * c5))))
            }));
            rest = tail;
        }
        out
    }

    fn value_at_end(&self, last: bool) -> f64 {
        if !last || self.t.len() == 1 {
            return self.c[0][0];
        }
        self.eval_inside(self.span().1)[0]
    }
}

/// The natural quintic spline's system at fixed times, factored once, for the splines of many
/// columns sampled at the same times (a motion table's coordinates): [`QuinticFit::spline`]
/// costs one banded solve per column instead of a factorisation.
#[derive(Clone, Debug)]
pub(crate) struct QuinticFit {
    t: Vec<f64>,
    /// The factored system (three or more knots).
    lu: Option<BandedLu>,
    /// Per row of the system, its right-hand side as `Σ −coef · (y_{i+1} − y_i)` over the
    /// (at most two) intervals `i` meeting at the row's knot.
    rhs: Vec<[(usize, f64); 2]>,
    /// How many of each row's two terms are used.
    rhs_len: Vec<u8>,
}

impl QuinticFit {
    /// The system for the strictly increasing times `t` (at least one).
    pub fn new(t: Vec<f64>) -> Self {
        let n = t.len();
        assert!(n >= 1, "QuinticFit: no times");
        if n < 3 {
            return QuinticFit { t, lu: None, rhs: Vec::new(), rhs_len: Vec::new() };
        }
        // Rows 2k and 2k + 1: p‴ and p⁗ at knot k; unknowns 2k = d_k, 2k + 1 = s_k. Each row is
        // scaled by the neighbouring intervals' h² (h³) so that its coefficients are O(1/h).
        let mut a = BandedLu::zeros(2 * n, 3, 3);
        let mut rhs = vec![[(0usize, 0.0); 2]; 2 * n];
        let mut rhs_len = vec![0u8; 2 * n];
        for k in 0..n {
            for (order, row) in [(0usize, 2 * k), (1, 2 * k + 1)] {
                // (interval, which end, sign): the right end of the interval before the knot
                // minus the left end of the interval after it.
                let mut parts: [(usize, usize, f64); 2] = [(0, 0, 0.0); 2];
                let mut len = 0;
                if k > 0 {
                    parts[len] = (k - 1, 2 + order, 1.0);
                    len += 1;
                }
                if k + 1 < n {
                    parts[len] = (k, order, -1.0);
                    len += 1;
                }
                let parts = &parts[..len];
                let hs: f64 = parts.iter().map(|&(i, _, _)| t[i + 1] - t[i]).sum::<f64>() / len as f64;
                let scale = hs.powi(2 + order as i32);
                for (j, &(i, end, sign)) in parts.iter().enumerate() {
                    let e = end_derivatives(t[i + 1] - t[i])[end];
                    let w = sign * scale;
                    rhs[row][j] = (i, w * e[0]);
                    for (col, coef) in [(2 * i, e[1]), (2 * i + 2, e[2]), (2 * i + 1, e[3]), (2 * i + 3, e[4])] {
                        a.add(row, col, w * coef);
                    }
                }
                rhs_len[row] = len as u8;
            }
        }
        let solved = a.factor();
        debug_assert!(solved, "the natural quintic spline's system is regular for 3 or more knots");
        QuinticFit { t, lu: Some(a), rhs, rhs_len }
    }

    /// The spline through `y_k` at this fit's times (as many values as times).
    pub fn spline(&self, y: &[f64]) -> QuinticSpline {
        let t = &self.t;
        let n = t.len();
        assert!(n == y.len(), "QuinticSpline: {} times for {} samples", n, y.len());
        let Some(lu) = &self.lu else {
            let c = if n == 1 {
                vec![[y[0], 0.0, 0.0, 0.0, 0.0, 0.0]]
            } else {
                vec![[y[0], (y[1] - y[0]) / (t[1] - t[0]), 0.0, 0.0, 0.0, 0.0]]
            };
            return QuinticSpline { t: t.clone(), c };
        };
        let mut b = vec![0.0; 2 * n];
        for (row, (terms, &len)) in self.rhs.iter().zip(&self.rhs_len).enumerate() {
            for &(i, coef) in &terms[..len as usize] {
                b[row] -= coef * (y[i + 1] - y[i]);
            }
        }
        lu.solve(&mut b);
        let c = (0..n - 1)
            .map(|k| {
                let h = t[k + 1] - t[k];
                let (d0, s0, d1, s1) = (b[2 * k], b[2 * k + 1], b[2 * k + 2], b[2 * k + 3]);
                let delta = y[k + 1] - y[k] - d0 * h - 0.5 * s0 * h * h;
                let e = d1 - d0 - s0 * h;
                let f = s1 - s0;
                let (h2, h3) = (h * h, h * h * h);
                [
                    y[k],
                    d0,
                    0.5 * s0,
                    10.0 * delta / h3 - 4.0 * e / h2 + f / (2.0 * h),
                    -15.0 * delta / (h3 * h) + 7.0 * e / h3 - f / h2,
                    6.0 * delta / (h3 * h2) - 3.0 * e / (h3 * h) + f / (2.0 * h3),
                ]
            })
            .collect();
        QuinticSpline { t: t.clone(), c }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_the_samples_and_has_continuous_jerk() {
        let h = 1.0 / 120.0;
        let y: Vec<f64> = (0..121).map(|k| (3.0 * k as f64 * h).sin() + 0.2 * k as f64 * h).collect();
        let s = QuinticSpline::new(0.0, h, &y);
        for (k, yk) in y.iter().enumerate() {
            assert!((s.eval(k as f64 * h)[0] - yk).abs() < 1e-10, "knot {k}");
        }
        for k in 1..120 {
            let t = k as f64 * h;
            let (l, r) = (s.eval(t - 1e-9), s.eval(t + 1e-9));
            assert!((l[3] - r[3]).abs() < 1e-4 * (1.0 + l[3].abs()), "jerk jumps at knot {k}: {} vs {}", l[3], r[3]);
        }
    }

    #[test]
    fn reproduces_quadratics_and_meets_the_natural_end_conditions_on_uneven_knots() {
        // A quadratic has s‴ = 0 everywhere: the natural spline is the quadratic itself.
        let t: Vec<f64> = (0..9).map(|k| k as f64 * 0.1 + 0.013 * ((k * k) % 5) as f64).collect();
        let q = |x: f64| 1.5 - 2.0 * x + 3.0 * x * x;
        let s = QuinticSpline::through(t.clone(), &t.iter().map(|x| q(*x)).collect::<Vec<_>>());
        for x in [0.05, 0.33, 0.71] {
            let [v, d1, d2, d3] = s.eval(x);
            assert!((v - q(x)).abs() < 1e-12 && (d1 - (-2.0 + 6.0 * x)).abs() < 1e-10, "{x}");
            assert!((d2 - 6.0).abs() < 1e-8 && d3.abs() < 1e-6, "{x}: {d2} {d3}");
        }
        // A cubic's third derivative is not zero: the natural spline bends it at the ends.
        let y: Vec<f64> = t.iter().map(|x| x * x * x).collect();
        let s = QuinticSpline::through(t.clone(), &y);
        let (a, b) = s.span();
        assert!(s.eval_inside(a)[3].abs() < 1e-8 && s.eval_inside(b)[3].abs() < 1e-8);
        for (x, v) in t.iter().zip(&y) {
            assert!((s.eval(*x)[0] - v).abs() < 1e-13);
        }
    }

    #[test]
    fn values_at_sorted_times_are_the_searched_values() {
        let t: Vec<f64> = (0..40).map(|k| k as f64 * 0.05 + 0.01 * ((k * 7) % 3) as f64).collect();
        let y: Vec<f64> = t.iter().map(|x| (2.0 * x).sin()).collect();
        let s = QuinticSpline::through(t.clone(), &y);
        let (a, b) = s.span();
        let at: Vec<f64> = (0..=997).map(|k| a + (b - a) * k as f64 / 997.0).chain([b, b]).collect();
        for (x, v) in at.iter().zip(s.values_at_sorted(&at)) {
            assert_eq!(v, s.eval(*x)[0], "{x}");
        }
    }

    #[test]
    fn values_at_sorted_times_interval_by_interval_are_the_walked_values_to_the_bit() {
        // Uneven knots; times before the first knot, on knots, between and past the last.
        let t: Vec<f64> = (0..30).map(|k| k as f64 * 0.01 + 0.003 * ((k * 5) % 4) as f64).collect();
        let y: Vec<f64> = t.iter().map(|x| (7.0 * x).cos() + x * x).collect();
        let s = QuinticSpline::through(t.clone(), &y);
        let (a, b) = s.span();
        let mut at: Vec<f64> = (0..2000).map(|k| a - 0.01 + (b - a + 0.02) * k as f64 / 1999.0).collect();
        at.extend_from_slice(&t);
        at.sort_by(f64::total_cmp);
        // The interval walk the evaluation replaced: the last `k` with `t_k ≤ t`, at most the
        // last interval.
        let last = s.c.len() - 1;
        let mut k = 0;
        let walked: Vec<f64> = at
            .iter()
            .map(|&x| {
                while k < last && s.t[k + 1] <= x {
                    k += 1;
                }
                let [y0, d0, a2, c3, c4, c5] = s.c[k];
                let h = x - s.t[k];
                y0 + h * (d0 + h * (a2 + h * (c3 + h * (c4 + h * c5))))
            })
            .collect();
        let got = s.values_at_sorted(&at);
        assert_eq!(got.len(), at.len());
        for ((x, u), v) in at.iter().zip(&walked).zip(&got) {
            assert_eq!(u.to_bits(), v.to_bits(), "{x}");
        }
        // One sample: a constant.
        let one = QuinticSpline::through(vec![0.5], &[2.0]);
        assert_eq!(one.values_at_sorted(&[0.5, 0.5]), vec![2.0, 2.0]);
    }
}
