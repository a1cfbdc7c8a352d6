//! Shared helpers for the integration tests.
#![allow(dead_code)]

use sinew::sim::initial::SplitMix64;
use sinew::Problem;
use std::path::PathBuf;

/// Path of a bundled problem file.
pub fn problem_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems").join(name)
}

/// Load a bundled problem.
pub fn load(name: &str) -> Problem {
    Problem::from_file(problem_path(name)).expect("bundled problem loads")
}

/// `k` random vectors of length `n` with entries uniform in `[-r, r]`.
pub fn random_vectors(rng: &mut SplitMix64, n: usize, r: f64) -> Vec<f64> {
    (0..n).map(|_| r * (2.0 * rng.uniform() - 1.0)).collect()
}

/// Relative error `‖a − b‖∞ / max(‖b‖∞, floor)`.
pub fn rel_err(a: &[f64], b: &[f64], floor: f64) -> f64 {
    let num = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let den = b.iter().map(|y| y.abs()).fold(0.0, f64::max).max(floor);
    num / den
}
