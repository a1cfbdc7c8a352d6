//! Pseudoinverse resolver (the paper's baseline) and its weighted least-norm variant.
//!
//! With `W = diag(w) > 0`: `u = W^{-1/2} (B_S W^{-1/2})⁺ b`, which for full row rank equals
//! `W⁻¹ B_Sᵀ (B_S W⁻¹ B_Sᵀ)⁻¹ b` (the least-`‖u‖_W` solution), and for `W = I` is `B_S⁺ b`.
//! The pseudoinverse comes from an SVD; singular values below `rel_cutoff · σ_max` are
//! treated as zero (a slack muscle has `Φ′ = 0`, so its column vanishes and it drops out).
//! When `B_S` loses row rank the result is the least-squares solution and the evaluation is
//! flagged [`ResolveStatus::Saturated`].

use super::{InnerProblem, Resolution, ResolveStatus, Resolver, ResolverKind};
use crate::math::DVec;
use serde::{Deserialize, Serialize};

/// Default relative singular-value cut-off: well above round-off (`≈ 1e-16 · cond`) and far
/// below the spread of the shoulder's `B_S` singular values (≈ 1e-3 … 1).
pub const DEFAULT_PINV_REL_CUTOFF: f64 = 1e-9;
/// Relative residual `‖B_S u − b‖/max(‖b‖, 1)` above which an evaluation counts as saturated.
pub const DEFAULT_PINV_RESIDUAL_TOL: f64 = 1e-8;

/// Pseudoinverse settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PinvSettings {
    /// Singular values below `rel_cutoff · σ_max` are zeroed (dimensionless).
    pub rel_cutoff: f64,
    /// Relative residual that flags an evaluation as saturated.
    pub residual_tol: f64,
}

impl Default for PinvSettings {
    fn default() -> Self {
        PinvSettings { rel_cutoff: DEFAULT_PINV_REL_CUTOFF, residual_tol: DEFAULT_PINV_RESIDUAL_TOL }
    }
}

/// The (weighted) pseudoinverse resolver.
#[derive(Clone, Debug)]
pub struct Pinv {
    settings: PinvSettings,
}

impl Pinv {
    /// New resolver.
    pub fn new(settings: PinvSettings) -> Self {
        Pinv { settings }
    }
}

impl Resolver for Pinv {
    fn kind(&self) -> ResolverKind {
        ResolverKind::Pinv
    }

    fn resolve(&mut self, p: &InnerProblem) -> Resolution {
        let m = p.b_s.ncols();
        let inv_sqrt_w = DVec::from_iterator(m, p.weights.iter().map(|w| 1.0 / w.sqrt()));
        let mut bw = p.b_s.clone();
        for j in 0..m {
            bw.column_mut(j).scale_mut(inv_sqrt_w[j]);
        }
        let svd = bw.svd(true, true);
        let smax = svd.singular_values.max();
        let eps = self.settings.rel_cutoff * smax;
        let u = match svd.solve(p.b, eps) {
            Ok(y) => y.component_mul(&inv_sqrt_w),
            Err(e) => {
                return Resolution {
                    u: DVec::zeros(m),
                    status: ResolveStatus::Failed(format!("SVD solve failed ({e}); u = 0")),
                    residual: p.b.norm(),
                    iterations: 0,
                }
            }
        };
        let residual = (p.b_s * &u - p.b).norm();
        let status = if smax > 0.0 && residual <= self.settings.residual_tol * p.b.norm().max(1.0) {
            ResolveStatus::Solved
        } else {
            ResolveStatus::Saturated
        };
        Resolution { u, status, residual, iterations: 0 }
    }
}
