//! Interpolating quintic B-spline on a uniform grid: `C⁴` in time, so a motion reference has
//! continuous position, velocity, acceleration and jerk (the backstepping law needs `q⃛_d`
//! inside `Ψ̇`).
//!
//! `s(t) = Σ_j c_j β⁵(x − j)`, `x = (t − t₀)/h + P`, with the centred quintic B-spline
//! `β⁵` (support `(−3, 3)`; `β⁵(0) = 66/120`, `β⁵(±1) = 26/120`, `β⁵(±2) = 1/120`). For
//! `u = 3 − |x| ∈ [0, 3]`:
//!
//! `β⁵⁽ʳ⁾(x) = (−sgn x)ʳ B⁽ʳ⁾(u)`,  `B⁽ʳ⁾(u) = 1/(5 − r)! Σ_{k=0}^{2} (−1)ᵏ C(6, k) (u − k)₊^{5−r}`
//!
//! (the truncated-power form of the B-spline evaluated from its nearer end, which keeps the
//! terms small). The coefficients `c` interpolate the samples, `Σ_j c_j β⁵(k − j) = y_k`; they
//! follow from the samples by Unser's recursive filter (Unser, "Splines: a perfect fit",
//! IEEE Signal Process. Mag. 16(6):22–38, 1999): gain `λ = Π_i (1 − z_i)(1 − 1/z_i)`, then for
//! each pole `z_i` of the quintic B-spline a causal pass `c⁺_k = y_k + z c⁺_{k−1}` and an
//! anti-causal pass `c⁻_k = z (c⁻_{k+1} − c⁺_k)`, with mirror boundary conditions.
//!
//! At the ends the samples are first extended by `P` odd reflections (`y₋ₖ = 2y₀ − yₖ`, as
//! the filter pads), which keeps value and slope at the ends; the mirror conditions then
//! apply `P` samples away, where their effect has decayed by `|z₁|^P` (`|z₁| ≈ 0.43`).

/// Poles of the quintic B-spline interpolation filter (Unser 1999, Table I).
pub const QUINTIC_POLES: [f64; 2] = [-0.430_575_347_099_973_7, -0.043_096_288_203_264_65];

/// Odd-reflection padding at each end (samples): `0.43^30 ≈ 1e-11`.
pub const SPLINE_PAD: usize = 30;

/// A quintic interpolating spline through `y_k` at `t₀ + k h`.
#[derive(Clone, Debug, PartialEq)]
pub struct QuinticSpline {
    t0: f64,
    h: f64,
    len: usize,
    pad: usize,
    coef: Vec<f64>,
}

impl QuinticSpline {
    /// The spline through `y` (at least one sample) sampled every `h` seconds from `t0`.
    pub fn new(t0: f64, h: f64, y: &[f64]) -> Self {
        let len = y.len();
        let pad = SPLINE_PAD.min(len.saturating_sub(1));
        let mut c = Vec::with_capacity(len + 2 * pad);
        for k in (1..=pad).rev() {
            c.push(2.0 * y[0] - y[k]);
        }
        c.extend_from_slice(y);
        for k in 1..=pad {
            c.push(2.0 * y[len - 1] - y[len - 1 - k]);
        }
        prefilter(&mut c);
        QuinticSpline { t0, h, len, pad, coef: c }
    }

    /// First and last sample times (s).
    pub fn span(&self) -> (f64, f64) {
        (self.t0, self.t0 + self.h * (self.len.saturating_sub(1)) as f64)
    }

    /// Value and first three time derivatives at `t`; outside the samples the end value is
    /// held with zero derivatives.
    pub fn eval(&self, t: f64) -> [f64; 4] {
        let (a, b) = self.span();
        let tc = t.clamp(a, b);
        let x = (tc - self.t0) / self.h + self.pad as f64;
        let base = x.floor() as isize;
        let np = self.coef.len() as isize;
        let mut out = [0.0; 4];
        for j in base - 2..=base + 3 {
            // Mirror indices beyond the padded grid (only reached for very short signals).
            let mut jj = j;
            if np > 1 {
                let period = 2 * (np - 1);
                jj = jj.rem_euclid(period);
                if jj >= np {
                    jj = period - jj;
                }
            } else {
                jj = 0;
            }
            let cj = self.coef[jj as usize];
            let d = beta5(x - j as f64);
            for r in 0..4 {
                out[r] += cj * d[r];
            }
        }
        let inv = 1.0 / self.h;
        out[1] *= inv;
        out[2] *= inv * inv;
        out[3] *= inv * inv * inv;
        if t < a || t > b {
            out[1] = 0.0;
            out[2] = 0.0;
            out[3] = 0.0;
        }
        out
    }
}

/// `β⁵` and its first three derivatives at `x` (zero outside `(−3, 3)`).
fn beta5(x: f64) -> [f64; 4] {
    let u = 3.0 - x.abs();
    if u <= 0.0 {
        return [0.0; 4];
    }
    const BINOM: [f64; 3] = [1.0, -6.0, 15.0];
    let mut p = [0.0; 4];
    for (k, w) in BINOM.iter().enumerate() {
        let v = u - k as f64;
        if v <= 0.0 {
            break;
        }
        let (v2, v3) = (v * v, v * v * v);
        p[0] += w * v3 * v2;
        p[1] += w * v2 * v2;
        p[2] += w * v3;
        p[3] += w * v2;
    }
    // 1/(5 − r)!
    let s = if x >= 0.0 { -1.0 } else { 1.0 };
    [p[0] / 120.0, s * p[1] / 24.0, p[2] / 6.0, s * p[3] / 2.0]
}

/// Replace samples by quintic B-spline coefficients in place (mirror boundaries).
fn prefilter(c: &mut [f64]) {
    let n = c.len();
    if n < 2 {
        return;
    }
    let lambda: f64 = QUINTIC_POLES.iter().map(|z| (1.0 - z) * (1.0 - 1.0 / z)).product();
    for v in c.iter_mut() {
        *v *= lambda;
    }
    for &z in &QUINTIC_POLES {
        // Causal initialisation for mirror boundaries: Σ_k z^k c_k, truncated where z^k < ε.
        let horizon = ((f64::EPSILON.ln() / z.abs().ln()).ceil() as usize).min(n);
        let mut zk = 1.0;
        let mut sum = 0.0;
        for v in c.iter().take(horizon) {
            sum += zk * v;
            zk *= z;
        }
        c[0] = sum;
        for k in 1..n {
            c[k] += z * c[k - 1];
        }
        c[n - 1] = (z / (z * z - 1.0)) * (c[n - 1] + z * c[n - 2]);
        for k in (0..n - 1).rev() {
            c[k] = z * (c[k + 1] - c[k]);
        }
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
}
