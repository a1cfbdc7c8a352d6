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
        let grid = TableGrid::new(time);
        let views: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
        let columns = self.filter_columns(&grid, &views);
        FilteredTable { time: grid.time, columns, dt_s: grid.dt_s }
    }

    /// The columns of a table whose times gave `grid`, each filtered on the grid's times as
    /// [`Lowpass::filter_table`] filters it (the same bits, whichever columns are filtered
    /// together): several calls on one grid share its resampling set-up.
    pub(crate) fn filter_columns(&self, grid: &TableGrid, columns: &[&[f64]]) -> Vec<Vec<f64>> {
        self.filter_columns_then(grid, columns, |_| ()).into_iter().map(|(c, ())| c).collect()
    }

    /// [`Lowpass::filter_columns`], and `then` of each filtered column, computed where the
    /// column was filtered (on the worker threads of a long table).
    pub(crate) fn filter_columns_then<T: Send>(
        &self,
        grid: &TableGrid,
        columns: &[&[f64]],
        then: impl Fn(&[f64]) -> T + Sync,
    ) -> Vec<(Vec<f64>, T)> {
        // Each column is independent: the columns are split between threads for a long table
        // (the result is the same bit for bit whatever the split).
        let work = |chunk: &[&[f64]]| -> Vec<(Vec<f64>, T)> {
            let mut cols: Vec<Vec<f64>> = chunk
                .iter()
                .map(|c| {
                    let y = pad_odd(c, grid.pad);
                    match &grid.fit {
                        Some(f) => f.spline(&y).values_at_sorted(&grid.time),
                        None => y,
                    }
                })
                .collect();
            let mut views: Vec<&mut [f64]> = cols.iter_mut().map(|c| c.as_mut_slice()).collect();
            self.passes(&mut views, grid.dt_s);
            cols.into_iter()
                .map(|c| {
                    let t = then(&c);
                    (c, t)
                })
                .collect()
        };
        // Resampling costs a spline fit per column besides the grid's samples.
        let input_rows = if grid.fit.is_some() { columns.first().map_or(0, |c| c.len()) } else { 0 };
        let work_samples = (grid.time.len() + FIT_SAMPLES_PER_ROW * input_rows) * columns.len();
        let threads = worker_threads(work_samples, columns.len());
        if threads <= 1 {
            return work(columns);
        }
        let per = columns.len().div_ceil(threads);
        std::thread::scope(|scope| {
            let handles: Vec<_> = columns.chunks(per).map(|chunk| scope.spawn(|| work(chunk))).collect();
            // A worker that panicked re-raises its panic here, as the same work on this
            // thread would.
            handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
        })
    }

    /// Forward pass, then the backward pass over the forward one's output read from its last
    /// sample to its first, in place, of every column (OpenSim's `Signal::LowpassIIR` on each,
    /// which reverses the signal, runs the same forward pass and reverses it back: the same
    /// arithmetic on the same samples in the same order).
    fn passes(&self, columns: &mut [&mut [f64]], dt_s: f64) {
        let sections = self.sections(dt_s);
        pass::<false>(&sections, columns);
        pass::<true>(&sections, columns);
    }
}

/// The times a table is filtered on ([`Lowpass::filter_table`]) and what resampling its
/// columns onto them needs: OpenSim's padding of `time` by `len/2` samples and, for uneven
/// times, the uniform grid at the smallest padded step with the natural quintic spline's
/// system on the padded times, factored once for every column (module docs).
#[derive(Clone, Debug)]
pub(crate) struct TableGrid {
    /// Samples of padding at each end.
    pad: usize,
    /// The padded, possibly resampled, times (s).
    time: Vec<f64>,
    /// The spline system on the padded times when they are uneven.
    fit: Option<QuinticFit>,
    /// The grid's step (s): the smallest step of the padded times.
    dt_s: f64,
}

impl TableGrid {
    /// The grid of a table at the strictly increasing times `time`.
    pub(crate) fn new(time: &[f64]) -> TableGrid {
        Self::with(time, |_, _| ()).0
    }

    /// [`TableGrid::new`], and `side` of the grid's times and step (s), computed beside the
    /// factorisation of the resampling spline's system (on a second thread for a long grid:
    /// the two need nothing of each other).
    pub(crate) fn with<R: Send>(time: &[f64], side: impl FnOnce(&[f64], f64) -> R + Send) -> (TableGrid, R) {
        let pad = time.len() / 2;
        let padded = pad_odd(time, pad);
        let dt_s = min_step(&padded);
        let len = padded.len();
        let uneven = len > 1 && (padded[len - 1] - padded[0]) / (len - 1) as f64 - dt_s > f64::EPSILON;
        if !uneven {
            let r = side(&padded, dt_s);
            return (TableGrid { pad, time: padded, fit: None, dt_s }, r);
        }
        // Uneven times: every column's spline through the padded times (one factorisation
        // for all), evaluated on the uniform grid `t₀ + k Δt_min`.
        let (t0, t1) = (padded[0], padded[len - 1]);
        let rows = ((t1 - t0) / dt_s).floor() as usize + 1;
        let time: Vec<f64> = (0..rows).map(|k| t0 + k as f64 * dt_s).collect();
        let (fit, r) = if worker_threads(rows, 2) > 1 {
            std::thread::scope(|scope| {
                let beside = scope.spawn(|| side(&time, dt_s));
                let fit = QuinticFit::new(padded);
                (fit, beside.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            })
        } else {
            (QuinticFit::new(padded), side(&time, dt_s))
        };
        (TableGrid { pad, time, fit: Some(fit), dt_s }, r)
    }

    /// The grid's times (s), given up.
    pub(crate) fn into_time(self) -> Vec<f64> {
        self.time
    }

    /// The times the columns are filtered at (s).
    pub(crate) fn time(&self) -> &[f64] {
        &self.time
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

/// What a resampled column's spline fit costs per input row, in samples of the filter (the
/// banded solve and the coefficients of an interval take about ten times a filtered sample):
/// the 3 000 padded rows of a 600 Hz force plate record filter on two threads.
const FIT_SAMPLES_PER_ROW: usize = 10;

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
/// first `N` outputs equal its first `N` inputs (OpenSim's start, see the module docs); with
/// `BACK` the pass reads each column from its last sample to its first (the pass over the
/// reversed column, written back in place, without the copies). The columns run side by side:
/// each recursion is a chain of dependent multiply–adds, and independent chains interleaved
/// keep the processor busy. Signals of at most `N` samples are left as they are.
fn pass<const BACK: bool>(sections: &[Section], columns: &mut [&mut [f64]]) {
    let order: usize = sections.iter().map(Section::order).sum();
    // Outputs of the first `order` samples as an affine function of the initial state:
    // y = free + O s, with `O` the same for every column.
    let run = |state: &[f64], input: &[f64], out: &mut [f64]| {
        let mut st = state.to_vec();
        out.copy_from_slice(input);
        cascade::<false>(sections, &mut [(out, &mut st)]);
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
    let mut head = vec![0.0; order];
    let mut states: Vec<Vec<f64>> = Vec::with_capacity(columns.len());
    for y in columns.iter() {
        if y.len() <= order {
            states.push(Vec::new());
            continue;
        }
        // The pass's first `order` samples: the column's last ones, last first, going back.
        if BACK {
            head.iter_mut().zip(y.iter().rev()).for_each(|(h, x)| *h = *x);
        } else {
            head.copy_from_slice(&y[..order]);
        }
        run(&zero_state, &head, &mut free);
        let rhs = nalgebra::DVector::from_iterator(order, head.iter().zip(&free).map(|(x, f)| x - f));
        states.push(match lu.solve(&rhs) {
            Some(s) => s.iter().copied().collect(),
            None => vec![0.0; order],
        });
    }
    // The cascade section by section over whole columns (each section's outputs are the next
    // one's inputs, so this is the sample-by-sample cascade to the bit), columns of one length
    // side by side with their delays in registers.
    let mut live: Vec<(&mut [f64], &mut Vec<f64>)> = columns
        .iter_mut()
        .zip(states.iter_mut())
        .filter(|(y, _)| y.len() > order)
        .map(|(y, s)| (&mut **y, s))
        .collect();
    live.sort_by_key(|(y, _)| y.len());
    cascade::<BACK>(sections, &mut live);
}

/// The cascade of `sections` over each column, in place (from its last sample back to its
/// first with `BACK`), from its delays (updated), section by section over whole columns. The
/// columns, sorted by length, run in groups of one length of at most [`MAX_LANES`], as even
/// as their number allows (9 columns as 5 and 4: a column alone runs at the recursion's
/// latency); each column's arithmetic is the same whatever its group.
fn cascade<const BACK: bool>(sections: &[Section], columns: &mut [(&mut [f64], &mut Vec<f64>)]) {
    let mut offset = 0;
    for s in sections {
        let mut rest = &mut columns[..];
        while !rest.is_empty() {
            let len = rest[0].0.len();
            let same = rest.iter().take_while(|(y, _)| y.len() == len).count();
            let width = same.div_ceil(same.div_ceil(MAX_LANES));
            let (group, tail) = rest.split_at_mut(width);
            match width {
                1 => section_lanes::<1, BACK>(s, offset, group),
                2 => section_lanes::<2, BACK>(s, offset, group),
                3 => section_lanes::<3, BACK>(s, offset, group),
                4 => section_lanes::<4, BACK>(s, offset, group),
                5 => section_lanes::<5, BACK>(s, offset, group),
                6 => section_lanes::<6, BACK>(s, offset, group),
                7 => section_lanes::<7, BACK>(s, offset, group),
                _ => section_lanes::<MAX_LANES, BACK>(s, offset, group),
            }
            rest = tail;
        }
        offset += s.order();
    }
}

/// Most columns filtered side by side by one section ([`section_lanes`]).
const MAX_LANES: usize = 8;

/// Section `s` over `W` columns of one length, in place (from the last sample back with
/// `BACK`), each with its delays at `state[offset..]` (updated), in transposed direct form II:
/// `y = b₀x + z₀`, `z₀ ← b₁x − a₁y + z₁`, `z₁ ← b₂x − a₂y` (first order: `z₀ ← b₁x − a₁y`).
fn section_lanes<const W: usize, const BACK: bool>(
    s: &Section,
    offset: usize,
    group: &mut [(&mut [f64], &mut Vec<f64>)],
) {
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
    assert!(ys.iter().all(|y| y.len() == len), "section_lanes: columns of different lengths");
    let at = |j: usize| if BACK { len - 1 - j } else { j };
    if second {
        for j in 0..len {
            let i = at(j);
            for c in 0..W {
                let x = ys[c][i];
                let out = b0 * x + z0[c];
                z0[c] = b1 * x - a1 * out + z1[c];
                z1[c] = b2 * x - a2 * out;
                ys[c][i] = out;
            }
        }
    } else {
        for j in 0..len {
            let i = at(j);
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

    /// Signals with OpenSim-like content: a slow sine, a faster one and a step, per column.
    fn signal(k: usize, len: usize) -> Vec<f64> {
        (0..len)
            .map(|i| {
                let t = i as f64 * 1e-3;
                (3.0 + k as f64 * 0.7 * t).sin()
                    + 0.1 * (40.0 * t + k as f64).cos()
                    + if i > len / 3 { 0.2 } else { 0.0 }
            })
            .collect()
    }

    /// The forward–backward passes as OpenSim composes them: a column alone, forward, a
    /// reversed copy, forward again, reversed back.
    fn one_column_reversed(sections: &[Section], x: &[f64]) -> Vec<f64> {
        let mut y = x.to_vec();
        pass::<false>(sections, &mut [y.as_mut_slice()]);
        y.reverse();
        pass::<false>(sections, &mut [y.as_mut_slice()]);
        y.reverse();
        y
    }

    #[test]
    fn columns_side_by_side_and_the_backward_pass_in_place_give_the_bits_of_one_column_reversed() {
        for order in [1, 3, 4] {
            let f = Lowpass { cutoff_hz: 6.0, order };
            let dt = 1e-3;
            let sections = f.sections(dt);
            // Every group width up to 8 and beyond (9 = 5 + 4, 17 = 6 + 6 + 5), columns of two
            // lengths, and columns too short to filter.
            for count in 1..=17 {
                let lens: Vec<usize> =
                    (0..count).map(|k| if k % 3 == 2 { 250 } else { 400 }).chain([order, 1]).collect();
                let cols: Vec<Vec<f64>> = lens.iter().enumerate().map(|(k, &n)| signal(k, n)).collect();
                let mut together = cols.clone();
                let mut views: Vec<&mut [f64]> = together.iter_mut().map(|c| c.as_mut_slice()).collect();
                f.passes(&mut views, dt);
                for (k, (x, y)) in cols.iter().zip(&together).enumerate() {
                    let alone = one_column_reversed(&sections, x);
                    assert!(
                        alone.iter().zip(y).all(|(a, b)| a.to_bits() == b.to_bits()),
                        "order {order}, {count} columns, column {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn columns_filtered_on_a_shared_grid_are_the_table_filters_columns() {
        // Uneven times (resampled), and a grid long enough for the worker threads.
        let time: Vec<f64> = (0..600).map(|k| k as f64 * 1e-3 + if k % 7 == 3 { 4e-4 } else { 0.0 }).collect();
        let cols: Vec<Vec<f64>> = (0..5).map(|k| signal(k, time.len())).collect();
        let f = Lowpass::new(6.0);
        let table = f.filter_table(&time, &cols);
        let grid = TableGrid::new(&time);
        assert_eq!(grid.time(), &table.time[..]);
        assert_eq!(grid.dt_s, table.dt_s);
        let same =
            |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        for (lo, hi) in [(0, 2), (2, 5), (4, 5)] {
            let views: Vec<&[f64]> = cols[lo..hi].iter().map(Vec::as_slice).collect();
            let got = f.filter_columns_then(&grid, &views, |c| c.iter().sum::<f64>());
            for (k, (c, total)) in got.iter().enumerate() {
                assert!(same(c, &table.columns[lo + k]), "column {}", lo + k);
                assert_eq!(*total, c.iter().sum::<f64>());
            }
        }
        let (beside, n) = TableGrid::with(&time, |t, dt| (t.len(), dt));
        assert_eq!(n, (table.time.len(), table.dt_s));
        assert_eq!(beside.time(), &table.time[..]);
    }
}
