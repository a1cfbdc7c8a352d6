//! Zero-phase Butterworth low-pass filtering as OpenSim's tools do it (`Storage::pad`, `Storage::lowpassIIR`).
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
//! ## Zero phase and the start of each pass (OpenSim's `Signal::LowpassIIR`)
//! The cascade runs forward, then backward over the reversed output: the phase cancels and
//! the magnitude is squared, `|H_ff(f)|² = 1/(1 + (f/f_c)^{2N})²` with the pre-warped
//! frequency, so a sine at `f_c` keeps half its amplitude. The default order is OpenSim's,
//! `N = 3` per pass. Each pass starts as OpenSim's does: its first `N` outputs are the first
//! `N` inputs, and from then on the filter's recursion runs. (For the cascade this is the
//! initial state whose first `N` outputs equal the inputs, found by an `N × N` solve: every
//! realisation of the same `H(z)` of order `N` obeys the same recursion from sample `N` on, so
//! the outputs are those of OpenSim's direct form.)
//!
//! ## Edges (OpenSim's `Storage::pad`)
//! The signal is first extended at both ends by an odd reflection about its end values,
//! `x₋ₖ = 2x₀ − xₖ` and `x_{L−1+k} = 2x_{L−1} − x_{L−1−k}` (times likewise), by `L/2` samples
//! (integer division of the length `L`), which keeps the value and slope at the ends and lets
//! the start-up of each pass die out before the signal proper. [`Lowpass::filtfilt`] drops the
//! padding afterwards; [`Lowpass::filter_table`], OpenSim's tools' pipeline, keeps it (the
//! tools fit their splines to the padded table).
//!
//! ## Uneven times (`Storage::lowpassIIR`)
//! When the padded times are not uniform — the mean step exceeds the smallest by more than
//! `f64::EPSILON`, as for any file whose times are printed to a few decimals — the padded
//! table is first resampled at the smallest step `Δt_min` from its first time,
//! `t₀ + k Δt_min` for `k = 0 … ⌊(t_end − t₀)/Δt_min⌋`, through the natural quintic
//! interpolating spline of each column ([`QuinticSpline`](super::QuinticSpline), OpenSim's `resample(Δt_min, 5)`), and
//! filtered at that step. So the filtered table's rows, and the frames OpenSim's tools
//! evaluate, lie on that grid (a 60 Hz file printed to 8 decimals drifts by ~1e-6 s over
//! 5 s).

use super::QuinticFit;
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Default filter order (per pass): OpenSim's third-order Butterworth
/// (`Signal::LowpassIIR`, opensim-core `OpenSim/Common/Signal.cpp`).
pub const DEFAULT_ORDER: usize = 3;

/// A zero-phase low-pass filter: cut-off and order. Part of a motion reference's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lowpass {
    /// Cut-off frequency `f_c` (Hz, > 0 and below half the sampling rate).
    pub cutoff_hz: f64,
    /// Butterworth order of each pass (1 … 8; default 3, OpenSim's).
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
    pub(crate) fn validate_for(&self, dt_s: f64) -> std::result::Result<(), FieldError> {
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

    /// Filter `x` (samples `dt_s` apart) forward and backward as OpenSim does, with its odd
    /// reflection padding by `len/2` samples dropped afterwards (see the module docs); returns
    /// a signal of the same length. Signals of at most `order` samples are returned as they
    /// are.
    pub fn filtfilt(&self, x: &[f64], dt_s: f64) -> Vec<f64> {
        let pad = x.len() / 2;
        let mut y = pad_odd(x, pad);
        self.passes(&mut [y.as_mut_slice()], dt_s);
        y[pad..pad + x.len()].to_vec()
    }

    /// OpenSim's `Storage::pad(len/2)` then `Storage::lowpassIIR(f_c)` of a table: the padded
    /// (and, for uneven times, resampled) times and every column filtered on them, the
    /// padding kept (module docs). `time` strictly increasing, every column as long.
    pub fn filter_table(&self, time: &[f64], columns: &[Vec<f64>]) -> FilteredTable {
        let pad = time.len() / 2;
        let padded = pad_odd(time, pad);
        let dt = min_step(&padded);
        let len = padded.len();
        let uneven = len > 1 && (padded[len - 1] - padded[0]) / (len - 1) as f64 - dt > f64::EPSILON;
        // Uneven times: every column's spline through the padded times (one factorisation for
        // all), evaluated on the uniform grid.
        let (grid, fit) = if uneven {
            let (t0, t1) = (padded[0], padded[len - 1]);
            let rows = ((t1 - t0) / dt).floor() as usize + 1;
            let new: Vec<f64> = (0..rows).map(|k| t0 + k as f64 * dt).collect();
            (new, Some(QuinticFit::new(padded)))
        } else {
            (padded, None)
        };
        // Each column is independent: the columns are split between threads for a long table
        // (the result is the same bit for bit whatever the split).
        let work = |chunk: &[Vec<f64>]| -> Vec<Vec<f64>> {
            let mut cols: Vec<Vec<f64>> = chunk
                .iter()
                .map(|c| {
                    let y = pad_odd(c, pad);
                    match &fit {
                        Some(f) => f.spline(&y).values_at_sorted(&grid),
                        None => y,
                    }
                })
                .collect();
            let mut views: Vec<&mut [f64]> = cols.iter_mut().map(|c| c.as_mut_slice()).collect();
            self.passes(&mut views, dt);
            cols
        };
        let threads = worker_threads(grid.len() * columns.len(), columns.len());
        let cols: Vec<Vec<f64>> = if threads <= 1 {
            work(columns)
        } else {
            let per = columns.len().div_ceil(threads);
            std::thread::scope(|scope| {
                let handles: Vec<_> = columns.chunks(per).map(|chunk| scope.spawn(|| work(chunk))).collect();
                // A worker that panicked re-raises its panic here, as the same work on this
                // thread would.
                handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
            })
        };
        FilteredTable { time: grid, columns: cols, dt_s: dt }
    }

    /// Forward pass, reverse, forward pass, reverse, in place, of every column (OpenSim's
    /// `Signal::LowpassIIR` on each).
    fn passes(&self, columns: &mut [&mut [f64]], dt_s: f64) {
        let sections = self.sections(dt_s);
        pass(&sections, columns);
        columns.iter_mut().for_each(|c| c.reverse());
        pass(&sections, columns);
        columns.iter_mut().for_each(|c| c.reverse());
    }
}

/// A table filtered as OpenSim's tools filter coordinates ([`Lowpass::filter_table`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FilteredTable {
    /// The padded, possibly resampled, times (s), uniformly spaced by `dt_s`.
    pub time: Vec<f64>,
    /// Each column filtered, at `time`.
    pub columns: Vec<Vec<f64>>,
    /// The sampling interval the filter ran at (s): the smallest step of the padded times.
    pub dt_s: f64,
}

/// `x` extended by `pad` samples at each end by odd reflection about its end values (OpenSim's
/// `Signal::Pad`): `2x₀ − x_k` before, `2x_{L−1} − x_{L−1−k}` after.
pub(crate) fn pad_odd(x: &[f64], pad: usize) -> Vec<f64> {
    let len = x.len();
    let pad = pad.min(len.saturating_sub(1));
    let mut y = Vec::with_capacity(len + 2 * pad);
    y.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
    y.extend_from_slice(x);
    y.extend((1..=pad).map(|k| 2.0 * x[len - 1] - x[len - 1 - k]));
    y
}

/// Samples (rows × columns) below which a table is filtered on the calling thread: a thread
/// costs tens of microseconds, a sample a few nanoseconds.
const PARALLEL_SAMPLES: usize = 200_000;

/// Threads to filter `samples` values in `columns` columns with: one for a small table, else
/// as many as the machine offers (at most one per column).
fn worker_threads(samples: usize, columns: usize) -> usize {
    if samples < PARALLEL_SAMPLES {
        return 1;
    }
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(columns).max(1)
}

/// The smallest step between consecutive times (`f64::INFINITY` for fewer than two).
fn min_step(t: &[f64]) -> f64 {
    t.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min)
}

/// One pass of the cascade over each of `columns`, in place, each started in the state whose
/// first `N` outputs equal its first `N` inputs (OpenSim's start, see the module docs). The
/// columns run side by side: each recursion is a chain of dependent multiply–adds, and
/// independent chains interleaved keep the processor busy. Signals of at most `N` samples are
/// left as they are.
fn pass(sections: &[Section], columns: &mut [&mut [f64]]) {
    let order: usize = sections.iter().map(Section::order).sum();
    // Outputs of the first `order` samples as an affine function of the initial state:
    // y = free + O s, with `O` the same for every column.
    let run = |state: &[f64], input: &[f64], out: &mut [f64]| {
        let mut st = state.to_vec();
        out.copy_from_slice(input);
        cascade(sections, &mut [(out, &mut st)]);
    };
    let mut o = nalgebra::DMatrix::<f64>::zeros(order, order);
    let zero_input = vec![0.0; order];
    let mut col = vec![0.0; order];
    for j in 0..order {
        let mut unit = vec![0.0; order];
        unit[j] = 1.0;
        run(&unit, &zero_input, &mut col);
        for i in 0..order {
            o[(i, j)] = col[i];
        }
    }
    let lu = o.lu();
    let zero_state = vec![0.0; order];
    let mut free = vec![0.0; order];
    let mut states: Vec<Vec<f64>> = Vec::with_capacity(columns.len());
    for y in columns.iter() {
        if y.len() <= order {
            states.push(Vec::new());
            continue;
        }
        let head = &y[..order];
        run(&zero_state, head, &mut free);
        let rhs = nalgebra::DVector::from_iterator(order, head.iter().zip(&free).map(|(x, f)| x - f));
        states.push(match lu.solve(&rhs) {
            Some(s) => s.iter().copied().collect(),
            None => vec![0.0; order],
        });
    }
    // The cascade section by section over whole columns (each section's outputs are the next
    // one's inputs, so this is the sample-by-sample cascade to the bit), LANES columns of one
    // length side by side with their delays in registers.
    let mut live: Vec<(&mut [f64], &mut Vec<f64>)> = columns
        .iter_mut()
        .zip(states.iter_mut())
        .filter(|(y, _)| y.len() > order)
        .map(|(y, s)| (&mut **y, s))
        .collect();
    live.sort_by_key(|(y, _)| y.len());
    cascade(sections, &mut live);
}

/// The cascade of `sections` over each column, in place, from its delays (updated), section by
/// section over whole columns, columns of one length `LANES` at a time, then two at a time
/// (sorted by length; each column's arithmetic is the same whatever its group).
fn cascade(sections: &[Section], columns: &mut [(&mut [f64], &mut Vec<f64>)]) {
    let mut offset = 0;
    for s in sections {
        let mut rest = &mut columns[..];
        while !rest.is_empty() {
            let len = rest[0].0.len();
            let same = rest.iter().take(LANES).take_while(|(y, _)| y.len() == len).count();
            // LANES at a time, then pairs: a column alone runs at the recursion's latency.
            let width = if same == LANES {
                LANES
            } else if same >= 2 {
                2
            } else {
                1
            };
            let (group, tail) = rest.split_at_mut(width);
            match width {
                LANES => section_lanes::<LANES>(s, offset, group),
                2 => section_lanes::<2>(s, offset, group),
                _ => section_lanes::<1>(s, offset, group),
            }
            rest = tail;
        }
        offset += s.order();
    }
}

/// Columns filtered side by side by one section ([`section_lanes`]).
const LANES: usize = 4;

/// Section `s` over `W` columns of one length, in place, each with its delays at
/// `state[offset..]` (updated), in transposed direct form II:
/// `y = b₀x + z₀`, `z₀ ← b₁x − a₁y + z₁`, `z₁ ← b₂x − a₂y` (first order: `z₀ ← b₁x − a₁y`).
fn section_lanes<const W: usize>(s: &Section, offset: usize, group: &mut [(&mut [f64], &mut Vec<f64>)]) {
    let [b0, b1, b2] = s.b;
    let [a1, a2] = s.a;
    let second = s.order() == 2;
    let mut z0 = [0.0; W];
    let mut z1 = [0.0; W];
    let mut ys: [&mut [f64]; W] = std::array::from_fn(|_| &mut [][..]);
    for (c, (y, state)) in group.iter_mut().enumerate() {
        z0[c] = state[offset];
        if second {
            z1[c] = state[offset + 1];
        }
        ys[c] = &mut **y;
    }
    let len = ys[0].len();
    if second {
        for i in 0..len {
            for c in 0..W {
                let x = ys[c][i];
                let out = b0 * x + z0[c];
                z0[c] = b1 * x - a1 * out + z1[c];
                z1[c] = b2 * x - a2 * out;
                ys[c][i] = out;
            }
        }
    } else {
        for i in 0..len {
            for c in 0..W {
                let x = ys[c][i];
                let out = b0 * x + z0[c];
                z0[c] = b1 * x - a1 * out;
                ys[c][i] = out;
            }
        }
    }
    for (c, (_, state)) in group.iter_mut().enumerate() {
        state[offset] = z0[c];
        if second {
            state[offset + 1] = z1[c];
        }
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
    /// 2 for a second-order section, 1 for the first-order one.
    pub fn order(&self) -> usize {
        if self.b[2] == 0.0 && self.a[1] == 0.0 {
            1
        } else {
            2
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
