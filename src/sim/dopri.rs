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
pub const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// Coupling coefficients `aᵢⱼ` (row `i` holds the `i` coefficients of stage `i + 1`).
pub const A: [&[f64]; 7] = [
    &[],
    &[1.0 / 5.0],
    &[3.0 / 40.0, 9.0 / 40.0],
    &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
    &[19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0],
    &[9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
    &[35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];

/// Weights `bᵢ` of the 5th-order solution (equal to the last row of [`A`]).
pub const B: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];

/// Error weights `eᵢ = bᵢ − b̂ᵢ` (5th- minus 4th-order weights).
pub const E: [f64; 7] = [
    35.0 / 384.0 - 5179.0 / 57600.0,
    0.0,
    500.0 / 1113.0 - 7571.0 / 16695.0,
    125.0 / 192.0 - 393.0 / 640.0,
    -2187.0 / 6784.0 + 92097.0 / 339200.0,
    11.0 / 84.0 - 187.0 / 2100.0,
    -1.0 / 40.0,
];

/// Dense-output weights `dᵢ` of Shampine's continuous extension.
pub const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// Order of the error estimate plus one: the exponent of the step-size rule is `−1/ORDER`.
pub const ORDER: f64 = 5.0;
/// Safety factor of the step-size rule.
pub const SAFETY: f64 = 0.9;
/// Largest growth of the step from one step to the next.
pub const MAX_GROWTH: f64 = 5.0;
/// Largest shrink of the step after a rejection.
pub const MAX_SHRINK: f64 = 0.2;

/// `out = x + h Σⱼ<i aᵢⱼ kⱼ`: the argument of stage `i` (1..=6).
pub fn stage_state(x: &DVec, k: &[DVec; 7], h: f64, i: usize, out: &mut DVec) {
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
pub const PI_BETA: f64 = 0.04;

/// Factor by which the step is multiplied after a step with error norm `err`, the previous
/// accepted step having had `err_prev`: `0.9·err^(−1/5 + 0.75β)·err_prev^β` within
/// `[0.2, 5]` (within `[0.2, 1]` right after a rejection). The `β` term (PI control) damps the
/// step-size oscillation an explicit method shows at the edge of its stability region.
pub fn step_factor(err: f64, err_prev: f64, after_rejection: bool) -> f64 {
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
pub struct DenseStep {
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
