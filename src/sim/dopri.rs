//! The Dormand–Prince 5(4) pair with its continuous extension: the coefficients, the error
//! norm, the step-size rule and the dense-output polynomial, independent of the closed loop
//! (the loop in [`super::run`] drives them; tests/suite/integrator.rs checks the orders on
//! equations with known solutions).
//!
//! Tableau (J. R. Dormand & P. J. Prince, "A family of embedded Runge–Kutta formulae",
//! *J. Comput. Appl. Math.* 6 (1980) 19–26; Hairer, Nørsett & Wanner, *Solving Ordinary
//! Differential Equations I*, 2nd ed., Springer 1993, Table II.5.2):
//!
//! ```text
//!  0    |
//!  1/5  | 1/5
//!  3/10 | 3/40        9/40
//!  4/5  | 44/45      −56/15       32/9
//!  8/9  | 19372/6561 −25360/2187  64448/6561  −212/729
//!  1    | 9017/3168  −355/33      46732/5247  49/176    −5103/18656
//!  1    | 35/384      0           500/1113    125/192   −2187/6784    11/84
//!  -----+-------------------------------------------------------------------------------
//!  y₁   | 35/384      0           500/1113    125/192   −2187/6784    11/84     0
//!  ŷ₁   | 5179/57600  0           7571/16695  393/640   −92097/339200 187/2100  1/40
//! ```
//!
//! The 7th stage is evaluated at `(t + h, y₁)`, so it is the first stage of the next step
//! ("first same as last": 6 evaluations per step). The local error estimate is
//! `y₁ − ŷ₁ = h Σ eᵢ kᵢ`. The dense output is Shampine's 4th-order continuous extension
//! (L. F. Shampine, "Some practical Runge–Kutta formulas", *Math. Comp.* 46 (1986) 135–150,
//! in the form of Hairer's DOPRI5 code): with `θ = (t − t₀)/h`, `θ' = 1 − θ`,
//!
//! ```text
//!  y(t₀ + θh) ≈ r₁ + θ(r₂ + θ'(r₃ + θ(r₄ + θ' r₅)))
//!  r₁ = y₀,  r₂ = y₁ − y₀,  r₃ = h k₁ − r₂,  r₄ = r₂ − h k₇ − r₃,  r₅ = h Σ dᵢ kᵢ
//! ```
//!
//! which is exact at `θ = 0` and `θ = 1` and matches the slopes `k₁`, `k₇` there.

use crate::math::DVec;

/// Nodes `cᵢ` (stage times as fractions of the step).
pub(crate) const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// Coupling coefficients `aᵢⱼ` (row `i` holds the `i` coefficients of stage `i + 1`).
pub(crate) const A: [&[f64]; 7] = [
    &[],
    &[1.0 / 5.0],
    &[3.0 / 40.0, 9.0 / 40.0],
    &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
    &[19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0],
    &[9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
    &[35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];

/// Weights `bᵢ` of the 5th-order solution: the last row of [`A`] (first same as last), which is
/// what the step uses; the tests check the two agree.
#[cfg(test)]
const B: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];

/// Error weights `eᵢ = bᵢ − b̂ᵢ` (5th- minus 4th-order weights).
pub(crate) const E: [f64; 7] = [
    35.0 / 384.0 - 5179.0 / 57600.0,
    0.0,
    500.0 / 1113.0 - 7571.0 / 16695.0,
    125.0 / 192.0 - 393.0 / 640.0,
    -2187.0 / 6784.0 + 92097.0 / 339200.0,
    11.0 / 84.0 - 187.0 / 2100.0,
    -1.0 / 40.0,
];

/// Dense-output weights `dᵢ` of Shampine's continuous extension.
pub(crate) const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// Order of the error estimate plus one: the exponent of the step-size rule is `−1/ORDER`.
pub(crate) const ORDER: f64 = 5.0;
/// Safety factor of the step-size rule.
pub(crate) const SAFETY: f64 = 0.9;
/// Largest growth of the step from one step to the next.
pub(crate) const MAX_GROWTH: f64 = 5.0;
/// Largest shrink of the step after a rejection.
pub(crate) const MAX_SHRINK: f64 = 0.2;

/// `out = x + h Σⱼ<i aᵢⱼ kⱼ`: the argument of stage `i` (1..=6).
pub(crate) fn stage_state(x: &DVec, k: &[DVec; 7], h: f64, i: usize, out: &mut DVec) {
    out.copy_from(x);
    for (j, a) in A[i].iter().enumerate() {
        if *a != 0.0 {
            out.axpy(h * a, &k[j], 1.0);
        }
    }
}

/// `‖err‖ = sqrt(mean_i (errᵢ / (atolᵢ + rtol·max(|x₀ᵢ|, |x₁ᵢ|)))²)` with
/// `err = h Σ eᵢ kᵢ` (accepted when ≤ 1); `atol` holds one absolute tolerance per state
/// component.
pub(crate) fn error_norm(x0: &DVec, x1: &DVec, k: &[DVec; 7], h: f64, rtol: f64, atol: &[f64]) -> f64 {
    let n = x0.len();
    let mut sum = 0.0;
    for r in 0..n {
        let mut e = 0.0;
        for (j, w) in E.iter().enumerate() {
            if *w != 0.0 {
                e += w * k[j][r];
            }
        }
        let sc = atol[r] + rtol * x0[r].abs().max(x1[r].abs());
        let v = h * e / sc;
        sum += v * v;
    }
    (sum / n.max(1) as f64).sqrt()
}

/// Exponent `β` of the previous error in the step-size rule (Gustafsson's PI control, the
/// value Hairer's DOPRI5 code recommends for this pair: 0.04).
pub(crate) const PI_BETA: f64 = 0.04;

/// Factor by which the step is multiplied after a step with error norm `err`, the previous
/// accepted step having had `err_prev`: `0.9·err^(−1/5 + 0.75β)·err_prev^β` within
/// `[0.2, 5]` (within `[0.2, 1]` right after a rejection). The `β` term (PI control) damps the
/// step-size oscillation an explicit method shows at the edge of its stability region.
pub(crate) fn step_factor(err: f64, err_prev: f64, after_rejection: bool) -> f64 {
    let max = if after_rejection { 1.0 } else { MAX_GROWTH };
    if !err.is_finite() {
        return MAX_SHRINK;
    }
    let err = err.max(1e-10);
    let fac = SAFETY * err.powf(-1.0 / ORDER + 0.75 * PI_BETA) * err_prev.max(1e-4).powf(PI_BETA);
    fac.clamp(MAX_SHRINK, max)
}

/// The coefficients `r₁ … r₅` of the dense output of one accepted step.
#[derive(Clone, Debug)]
pub(crate) struct DenseStep {
    /// `r₁ … r₅` (see the module docs).
    pub r: [DVec; 5],
}

impl DenseStep {
    /// Buffers for a state of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        DenseStep { r: std::array::from_fn(|_| DVec::zeros(dim)) }
    }

    /// Fill from the step `x₀ → x₁` of size `h` with stages `k` (`k[6]` at `(t + h, x₁)`).
    pub fn fill(&mut self, x0: &DVec, x1: &DVec, k: &[DVec; 7], h: f64) {
        let [r1, r2, r3, r4, r5] = &mut self.r;
        r1.copy_from(x0);
        r2.copy_from(x1);
        *r2 -= x0;
        r3.copy_from(&k[0]);
        *r3 *= h;
        *r3 -= &*r2;
        r4.copy_from(r2);
        r4.axpy(-h, &k[6], 1.0);
        *r4 -= &*r3;
        r5.fill(0.0);
        for (j, d) in D.iter().enumerate() {
            if *d != 0.0 {
                r5.axpy(h * d, &k[j], 1.0);
            }
        }
    }

    /// The state at the fraction `theta ∈ [0, 1]` of the step, into `out`.
    pub fn at(&self, theta: f64, out: &mut DVec) {
        let t1 = 1.0 - theta;
        let [r1, r2, r3, r4, r5] = &self.r;
        for i in 0..out.len() {
            out[i] = r1[i] + theta * (r2[i] + t1 * (r3[i] + theta * (r4[i] + t1 * r5[i])));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ẋ = f(t, x)` of the damped oscillator `ẍ + 2ζω ẋ + ω² x = 0` (ω = 3, ζ = 0.1).
    fn oscillator(x: &DVec, out: &mut DVec) {
        let (w, z) = (3.0, 0.1);
        out[0] = x[1];
        out[1] = -2.0 * z * w * x[1] - w * w * x[0];
    }

    /// Its exact solution from `x(0) = (1, 0)`.
    fn exact(t: f64) -> [f64; 2] {
        let (w, z) = (3.0f64, 0.1f64);
        let wd = w * (1.0 - z * z).sqrt();
        let a = z * w / wd;
        let e = (-z * w * t).exp();
        let x = e * ((wd * t).cos() + a * (wd * t).sin());
        let v =
            e * (-(z * w) * ((wd * t).cos() + a * (wd * t).sin()) + (-wd * (wd * t).sin() + a * wd * (wd * t).cos()));
        [x, v]
    }

    /// One Dormand–Prince step of `h` from `x` at `t = 0` with the module's tableau; returns
    /// `(x₁, error estimate, dense output)`.
    fn one_step(x: &DVec, h: f64) -> (DVec, DVec, DenseStep) {
        let mut k: [DVec; 7] = std::array::from_fn(|_| DVec::zeros(2));
        oscillator(x, &mut k[0]);
        let mut xi = DVec::zeros(2);
        for i in 1..7 {
            stage_state(x, &k, h, i, &mut xi);
            let mut ki = DVec::zeros(2);
            oscillator(&xi, &mut ki);
            k[i] = ki;
        }
        let mut err = DVec::zeros(2);
        for (j, e) in E.iter().enumerate() {
            err.axpy(h * e, &k[j], 1.0);
        }
        let mut dense = DenseStep::new(2);
        dense.fill(x, &xi, &k, h);
        (xi, err, dense)
    }

    #[test]
    fn the_pair_and_its_dense_output_have_their_orders() {
        let x0 = DVec::from_vec(vec![1.0, 0.0]);
        // Consistency of the tableau: the rows of A sum to the nodes, the weights to 1.
        for (i, row) in A.iter().enumerate() {
            assert!((row.iter().sum::<f64>() - C[i]).abs() < 1e-14, "row {i}");
        }
        assert!((B.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(A[6].iter().zip(&B).all(|(a, b)| a == b), "first same as last: A's last row is B");
        assert!(E.iter().sum::<f64>().abs() < 1e-14);
        let mut local = Vec::new();
        let mut estimate = Vec::new();
        let mut dense_err = Vec::new();
        for h in [0.1, 0.05, 0.025] {
            let (x1, err, dense) = one_step(&x0, h);
            let e = exact(h);
            local.push(((x1[0] - e[0]).powi(2) + (x1[1] - e[1]).powi(2)).sqrt());
            estimate.push(err.norm());
            // Dense output: exact at both ends, accurate inside.
            let mut xd = DVec::zeros(2);
            dense.at(0.0, &mut xd);
            assert!((&xd - &x0).amax() < 1e-15);
            dense.at(1.0, &mut xd);
            assert!((&xd - &x1).amax() < 1e-15);
            let mut worst: f64 = 0.0;
            for s in 1..10 {
                let theta = s as f64 / 10.0;
                dense.at(theta, &mut xd);
                let e = exact(theta * h);
                worst = worst.max((xd[0] - e[0]).abs().max((xd[1] - e[1]).abs()));
            }
            dense_err.push(worst);
        }
        // Local error of the 5th-order solution O(h⁶): halving h divides it by ~64; the
        // estimate (4th-order) O(h⁵): by ~32; the dense output (4th order) O(h⁵): by ~32.
        for w in local.windows(2) {
            let r = w[0] / w[1];
            assert!(r > 45.0 && r < 90.0, "local error ratio {r} ({local:?})");
        }
        for (name, v) in [("estimate", &estimate), ("dense output", &dense_err)] {
            for w in v.windows(2) {
                let r = w[0] / w[1];
                assert!(r > 22.0 && r < 45.0, "{name} ratio {r} ({v:?})");
            }
        }
    }

    #[test]
    fn step_factor_grows_shrinks_and_is_bounded() {
        assert!(step_factor(1e-12, 1e-4, false) <= MAX_GROWTH + 1e-12);
        assert!(step_factor(1e-12, 1e-4, true) <= 1.0);
        assert!(step_factor(1e6, 1.0, false) >= MAX_SHRINK);
        assert!(step_factor(2.0, 1.0, false) < 1.0);
        assert!(step_factor(0.01, 0.01, false) > 1.0);
        assert_eq!(step_factor(f64::INFINITY, 1.0, false), MAX_SHRINK);
    }
}
