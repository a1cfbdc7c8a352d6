//! Natural cubic spline through samples `(t_k, y_k)`: `C²` in `t`, second derivatives `m_k`
//! at the knots from the tridiagonal system of the natural end conditions (`m₀ = m_{N−1} = 0`),
//! solved by the Thomas algorithm. Used for tabulated references and load tables.

/// Natural cubic spline through `(t_k, y_k)`: second derivatives `m_k` at the knots.
#[derive(Clone, Debug, PartialEq)]
pub struct CubicSpline {
    t: Vec<f64>,
    y: Vec<f64>,
    m: Vec<f64>,
}

impl CubicSpline {
    /// The spline through `(t_k, y_k)` (`t` strictly increasing, at least one knot).
    pub fn new(t: Vec<f64>, y: Vec<f64>) -> Self {
        let n = t.len();
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for interior second derivatives (Thomas algorithm).
            let mut sub = vec![0.0; n];
            let mut diag = vec![0.0; n];
            let mut sup = vec![0.0; n];
            let mut rhs = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = t[i] - t[i - 1];
                let h1 = t[i + 1] - t[i];
                sub[i] = h0 / 6.0;
                diag[i] = (h0 + h1) / 3.0;
                sup[i] = h1 / 6.0;
                rhs[i] = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
            }
            for i in 2..n - 1 {
                let w = sub[i] / diag[i - 1];
                diag[i] -= w * sup[i - 1];
                rhs[i] -= w * rhs[i - 1];
            }
            for i in (1..n - 1).rev() {
                let next = if i + 1 < n - 1 { m[i + 1] } else { 0.0 };
                m[i] = (rhs[i] - sup[i] * next) / diag[i];
            }
        }
        CubicSpline { t, y, m }
    }

    /// Value and three derivatives at `x`; constant outside the knots.
    pub fn eval(&self, x: f64) -> [f64; 4] {
        let n = self.t.len();
        if n == 1 || x <= self.t[0] {
            return [self.y[0], 0.0, 0.0, 0.0];
        }
        if x >= self.t[n - 1] {
            return [self.y[n - 1], 0.0, 0.0, 0.0];
        }
        self.segment(x)
    }

    /// The last sample `y_{N−1}`.
    pub(crate) fn last_value(&self) -> f64 {
        *self.y.last().unwrap_or(&0.0)
    }

    /// The first and last knot (s).
    pub(crate) fn span(&self) -> (f64, f64) {
        (self.t[0], self.t[self.t.len() - 1])
    }

    /// Value and three derivatives of the cubic of the segment holding `x` (the first or
    /// last segment for `x` outside the knots); needs at least two knots.
    pub fn segment(&self, x: f64) -> [f64; 4] {
        self.segment_at(self.interval(x), x)
    }

    /// The segment [`CubicSpline::segment`] evaluates at `x`: the last `k ≤ n − 2` with
    /// `t_k ≤ x` (0 before the first knot).
    pub(crate) fn interval(&self, x: f64) -> usize {
        match self.t.partition_point(|&tk| tk <= x) {
            0 => 0,
            p => (p - 1).min(self.t.len() - 2),
        }
    }

    /// Whether `t_k ≤ x < t_{k+1}`: then `k` is [`CubicSpline::interval`]`(x)` and `x` lies
    /// inside the knots (a spline on the same knots as another can take its search's result).
    pub(crate) fn holds(&self, k: usize, x: f64) -> bool {
        k + 1 < self.t.len() && self.t[k] <= x && x < self.t[k + 1]
    }

    /// [`CubicSpline::segment`] on the segment `k` (`k ≤ n − 2`).
    pub(crate) fn segment_at(&self, k: usize, x: f64) -> [f64; 4] {
        let h = self.t[k + 1] - self.t[k];
        let (a, b) = ((self.t[k + 1] - x) / h, (x - self.t[k]) / h);
        let (m0, m1, y0, y1) = (self.m[k], self.m[k + 1], self.y[k], self.y[k + 1]);
        let val = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let d1 = (y1 - y0) / h - (3.0 * a * a - 1.0) * h * m0 / 6.0 + (3.0 * b * b - 1.0) * h * m1 / 6.0;
        let d2 = a * m0 + b * m1;
        let d3 = (m1 - m0) / h;
        [val, d1, d2, d3]
    }
}
