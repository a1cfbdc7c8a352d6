//! A minimal progress bar on stderr, shown only for runs longer than a second.

use std::io::Write;
use std::time::{Duration, Instant};

/// Delay before the bar appears.
const SHOW_AFTER: Duration = Duration::from_secs(1);
/// Minimum time between redraws.
const REDRAW_EVERY: Duration = Duration::from_millis(200);

/// Progress over `total` units of work.
pub struct Progress {
    enabled: bool,
    label: String,
    total: usize,
    start: Instant,
    last: Option<Instant>,
}

impl Progress {
    /// New bar; `enabled = false` makes every call a no-op.
    pub fn new(enabled: bool, label: &str, total: usize) -> Self {
        Progress { enabled, label: label.to_string(), total: total.max(1), start: Instant::now(), last: None }
    }

    /// Report `done` units finished.
    pub fn tick(&mut self, done: usize) {
        if !self.enabled || self.start.elapsed() < SHOW_AFTER {
            return;
        }
        if self.last.is_some_and(|l| l.elapsed() < REDRAW_EVERY) && done < self.total {
            return;
        }
        self.last = Some(Instant::now());
        let frac = done as f64 / self.total as f64;
        let width = 30;
        let filled = (frac * width as f64).round() as usize;
        let elapsed = self.start.elapsed().as_secs_f64();
        let eta = if frac > 0.0 { elapsed * (1.0 - frac) / frac } else { 0.0 };
        eprint!(
            "\r{} [{}{}] {:5.1}%  {:.1}s elapsed, ~{:.1}s left ",
            self.label,
            "#".repeat(filled.min(width)),
            " ".repeat(width - filled.min(width)),
            100.0 * frac,
            elapsed,
            eta
        );
        let _ = std::io::stderr().flush();
    }

    /// End the bar (newline if it was shown).
    pub fn finish(&mut self) {
        if self.enabled && self.last.is_some() {
            eprintln!();
        }
    }
}
