//! Zero-phase Butterworth low-pass filtering of uniformly sampled signals (`filtfilt`).
//!
//! ## Design
//! The analog Butterworth prototype of order `N` with cut-off 1 rad/s has its poles on the
//! unit circle, `p_k = exp(iπ(2k + N − 1)/(2N))`, `k = 1 … N`, so `|H(iΩ)|² = 1/(1 + Ω^{2N})`.
//! It is factored into second-order sections `1/(s² + 2ζ_k s + 1)` with
//! `ζ_k = sin(π(2k − 1)/(2N))`, `k = 1 … ⌊N/2⌋`, and, for odd `N`, one first-order section
//! `1/(s + 1)`. Each section is mapped to the sampled domain by the bilinear transform with
//! pre-warping, `s = (1/K)(1 − z⁻¹)/(1 + z⁻¹)`, `K = tan(π f_c / f_s)`, so that the digital
//! filter has exactly `|H| = 1/√2` at `f_c`:
//!
//! * second order: `b = K²(1, 2, 1)/a₀`, `a₁ = 2(K² − 1)/a₀`, `a₂ = (1 − 2ζK + K²)/a₀`,
//!   `a₀ = 1 + 2ζK + K²`;
//! * first order: `b = K(1, 1)/(1 + K)`, `a₁ = (K − 1)/(1 + K)`.
//!
//! Every section has unit gain at DC.
//!
//! ## Zero phase
//! The cascade runs forward, then backward over the reversed output: the phase cancels and
//! the magnitude is squared, `|H_ff(f)|² = 1/(1 + (f/f_c)^{2N})²` with the pre-warped
//! frequency, so a sine at `f_c` keeps half its amplitude. (OpenSim's `Signal::LowpassIIR`
//! does the same with a third-order design; the default here is the spec's fourth order.)
//!
//! ## Edges
//! As OpenSim's tools (`Storage::pad` before `lowpassIIR`), the signal is first extended at
//! both ends by an odd reflection about its end values, `x₋ₖ = 2x₀ − xₖ` and
//! `x_{N−1+k} = 2x_{N−1} − x_{N−1−k}`, which keeps the value and slope at the ends; here by
//! `min(len − 1, max(len/2, 3·(order + 1)))` samples (OpenSim pads `len/2`). Before that the
//! line through the two end samples is subtracted (and added back after filtering): a line
//! passes a unit-gain zero-phase filter unchanged, and without it the padded signal starts
//! and ends at zero, so the passes (started at rest) have no start-up transient and a ramp
//! comes out exactly a ramp. The padding is dropped after filtering.

use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Default filter order (per pass): the spec's fourth-order Butterworth.
pub const DEFAULT_ORDER: usize = 4;

/// A zero-phase low-pass filter: cut-off and order. Part of a motion reference's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lowpass {
    /// Cut-off frequency `f_c` (Hz, > 0 and below half the sampling rate).
    pub cutoff_hz: f64,
    /// Butterworth order of each pass (1 … 8; default 4).
    #[serde(default = "default_order")]
    pub order: usize,
}

fn default_order() -> usize {
    DEFAULT_ORDER
}

/// The largest accepted order (high orders gain nothing on motion data and lose accuracy).
pub const MAX_ORDER: usize = 8;

impl Lowpass {
    /// A filter of the default order at `cutoff_hz`.
    pub fn new(cutoff_hz: f64) -> Self {
        Lowpass { cutoff_hz, order: DEFAULT_ORDER }
    }

    /// Check the cut-off and the order: `(field, reason)` on failure.
    pub fn validate(&self) -> std::result::Result<(), FieldError> {
        if !(self.cutoff_hz.is_finite() && self.cutoff_hz > 0.0) {
            return Err(FieldError::new("lowpass_hz", format!("must be positive and finite, got {}", self.cutoff_hz)));
        }
        if self.order == 0 || self.order > MAX_ORDER {
            return Err(FieldError::new("lowpass_order", format!("must be in 1 … {MAX_ORDER}, got {}", self.order)));
        }
        Ok(())
    }

    /// [`Lowpass::validate`], and the cut-off below half the sampling rate `1/dt_s`.
    pub fn validate_for(&self, dt_s: f64) -> std::result::Result<(), FieldError> {
        self.validate()?;
        let nyquist = 0.5 / dt_s;
        if self.cutoff_hz >= nyquist {
            return Err(FieldError::new(
                "lowpass_hz",
                format!(
                    "{} Hz is not below half the sampling rate ({nyquist:.3} Hz at {:.6} s per sample)",
                    self.cutoff_hz, dt_s
                ),
            ));
        }
        Ok(())
    }

    /// The second- (and first-) order sections of this filter at sampling interval `dt_s`.
    pub fn sections(&self, dt_s: f64) -> Vec<Section> {
        let k = (std::f64::consts::PI * self.cutoff_hz * dt_s).tan();
        let n = self.order;
        let mut out = Vec::with_capacity(n / 2 + 1);
        for j in 1..=n / 2 {
            let zeta = (std::f64::consts::PI * (2 * j - 1) as f64 / (2 * n) as f64).sin();
            let a0 = 1.0 + 2.0 * zeta * k + k * k;
            let g = k * k / a0;
            out.push(Section {
                b: [g, 2.0 * g, g],
                a: [2.0 * (k * k - 1.0) / a0, (1.0 - 2.0 * zeta * k + k * k) / a0],
            });
        }
        if n % 2 == 1 {
            let g = k / (1.0 + k);
            out.push(Section { b: [g, g, 0.0], a: [(k - 1.0) / (1.0 + k), 0.0] });
        }
        out
    }

    /// Filter `x` (samples `dt_s` apart) forward and backward, with odd-reflection padding
    /// (see the module docs); returns a signal of the same length. Signals shorter than 2
    /// samples are returned as they are.
    pub fn filtfilt(&self, x: &[f64], dt_s: f64) -> Vec<f64> {
        let len = x.len();
        if len < 2 {
            return x.to_vec();
        }
        let pad = (len / 2).max(3 * (self.order + 1)).min(len - 1);
        // The line through the end samples passes the filter unchanged (unit DC gain, zero
        // phase): take it out, so that the padded signal starts and ends at zero.
        let (x0, slope) = (x[0], (x[len - 1] - x[0]) / (len - 1) as f64);
        let line = |k: usize| x0 + slope * k as f64;
        let d: Vec<f64> = x.iter().enumerate().map(|(k, v)| v - line(k)).collect();
        let mut y = Vec::with_capacity(len + 2 * pad);
        for k in (1..=pad).rev() {
            y.push(-d[k]);
        }
        y.extend_from_slice(&d);
        for k in 1..=pad {
            y.push(-d[len - 1 - k]);
        }
        let sections = self.sections(dt_s);
        for s in &sections {
            s.run(&mut y);
        }
        y.reverse();
        for s in &sections {
            s.run(&mut y);
        }
        y.reverse();
        (0..len).map(|k| y[pad + k] + line(k)).collect()
    }
}

/// One section `H(z) = (b₀ + b₁z⁻¹ + b₂z⁻²)/(1 + a₁z⁻¹ + a₂z⁻²)` (first order: `b₂ = a₂ = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section {
    /// Numerator `b₀, b₁, b₂`.
    pub b: [f64; 3],
    /// Denominator `a₁, a₂` (`a₀ = 1`).
    pub a: [f64; 2],
}

impl Section {
    /// Filter `y` in place (transposed direct form II), starting in the steady state of a
    /// constant input equal to `y[0]` (unit DC gain: the output equals the input there; `y[0]`
    /// is zero after the detrending of [`Lowpass::filtfilt`], for the backward pass nearly so).
    fn run(&self, y: &mut [f64]) {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let x0 = y[0];
        let mut d2 = (b2 - a2) * x0;
        let mut d1 = (b1 - a1) * x0 + d2;
        for v in y.iter_mut() {
            let x = *v;
            let out = b0 * x + d1;
            d1 = b1 * x - a1 * out + d2;
            d2 = b2 * x - a2 * out;
            *v = out;
        }
    }

    /// `|H(e^{iω})|` at `f` Hz for sampling interval `dt_s`.
    pub fn gain(&self, f: f64, dt_s: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f * dt_s;
        let z1 = (w.cos(), -w.sin());
        let z2 = ((2.0 * w).cos(), -(2.0 * w).sin());
        let num = (self.b[0] + self.b[1] * z1.0 + self.b[2] * z2.0, self.b[1] * z1.1 + self.b[2] * z2.1);
        let den = (1.0 + self.a[0] * z1.0 + self.a[1] * z2.0, self.a[0] * z1.1 + self.a[1] * z2.1);
        (num.0.hypot(num.1)) / (den.0.hypot(den.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_have_unit_dc_gain_and_half_power_at_the_cut_off() {
        for order in 1..=MAX_ORDER {
            let f = Lowpass { cutoff_hz: 6.0, order };
            let dt = 1.0 / 120.0;
            let s = f.sections(dt);
            let g = |hz: f64| s.iter().map(|x| x.gain(hz, dt)).product::<f64>();
            assert!((g(0.0) - 1.0).abs() < 1e-12, "order {order}");
            assert!((g(6.0) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "order {order}: {}", g(6.0));
        }
    }
}
