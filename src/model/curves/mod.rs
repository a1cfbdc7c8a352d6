//! OpenSim's muscle curve families, as pure functions of normalised quantities.
//!
//! Four families, each equal to OpenSim 4.6's own curve functions (the first three
//! cross-checked by `tools/crosscheck/opensim_curves.py` at hundreds of points per curve;
//! Schutte's curves are the muscle's `SimmSpline`s, checked against OpenSim's properties by
//! `opensim_model.py`, and its velocity relation is OpenSim's `calcFiberVelocity`,
//! `tests/suite/schutte1993.rs`):
//!
//! | family | paper | OpenSim class | file |
//! |---|---|---|---|
//! | [`Thelen2003`] | Thelen, *J. Biomech. Eng.* 125:70–77 (2003) | `Thelen2003Muscle` | [`thelen2003`] |
//! | [`DeGroote2016`] | De Groote et al., *Ann. Biomed. Eng.* 44:2922–2936 (2016) | `DeGrooteFregly2016Muscle` | [`degroote2016`] |
//! | [`Millard2012`] | Millard et al., *J. Biomech. Eng.* 135:021005 (2013) | `Millard2012EquilibriumMuscle` | [`millard2012`] (on `bezier`) |
//! | [`Schutte1993`] | Schutte et al., *IEEE Trans. Rehab. Eng.* 1:109–125 (1993) | `Schutte1993Muscle_Deprecated` | [`schutte1993`] (the muscle's own splines) |
//!
//! The authors' curves of model-shoulder.md stay in [`crate::model::muscle`].
//!
//! ## Conventions (OpenSim's)
//! * normalised fibre length `l̃ = L_M / L_opt` (dimensionless);
//! * normalised fibre velocity `ṽ = v_M / V_max` with `V_max` in m/s (OpenSim's
//!   `max_contraction_velocity` × `L_opt`); **positive = lengthening** (eccentric),
//!   negative = shortening (concentric). This is the opposite sign of sinew's `u`;
//! * tendon strain `ε = (L_T − L_slack)/L_slack` (OpenSim's normalised tendon length minus 1);
//! * normalised forces `f̃ = F / F_max`: tendon `f̃_T(ε)`, active force–length `f_L(l̃)`,
//!   passive fibre `f_PE(l̃)`, force–velocity multiplier `f_V(ṽ)`.
//!
//! Every family offers the same methods, all `f64 → f64`, allocation-free and panic-free
//! for any finite input: `tendon_force`, `tendon_force_slope`, `tendon_strain` (inverse),
//! `active_force_length` (+ `_slope`), `passive_force_length` (+ `_slope`),
//! `force_velocity` (+ `_slope`), `force_velocity_inverse`, `minimum_activation` and
//! `max_eccentric_multiplier`. The fibre force along the fibre is
//! `F_M = F_max (a f_L(l̃) f_V(ṽ) + f_PE(l̃) + β ṽ)` with the fibre damping `β` of the family
//! (zero unless stated), and the tendon carries `F_T = F_M cos α`.
//!
//! ## Pennation (constant fibre thickness, OpenSim's `MuscleFixedWidthPennationModel`)
//! The fibre height `h = L_opt sin α_opt` is constant, so `sin α = h / L_M`,
//! `cos α = √(L_M² − h²)/L_M` and `L_MT = L_T + L_M cos α`. See [`pennation`].

pub(crate) mod bezier;
pub mod degroote2016;
pub mod millard2012;
pub mod schutte1993;
pub mod thelen2003;

pub use degroote2016::DeGroote2016;
pub use millard2012::{Millard2012, Millard2012Params};
pub use schutte1993::{Schutte1993, Schutte1993Params};
pub use thelen2003::Thelen2003;

/// The geometry of a pennated fibre at one length (constant-thickness model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pennation {
    /// Fibre height `h = L_opt sin α_opt` (m), the same at every fibre length.
    pub height: f64,
    /// `cos α = √(L_M² − h²)/L_M` (dimensionless, in [0, 1]).
    pub cos_alpha: f64,
    /// `sin α = h/L_M` (dimensionless, in [0, 1]).
    pub sin_alpha: f64,
    /// The fibre's projection on the line of action `x = L_M cos α = √(L_M² − h²)` (m).
    pub along_tendon: f64,
}

/// Pennation of a fibre of length `l_m` (m) whose pennation angle is `alpha_opt` (rad) at the
/// optimal length `l_opt` (m), with constant fibre height `h = L_opt sin α_opt` (OpenSim's
/// `MuscleFixedWidthPennationModel`; Millard et al. 2013, Eq. 11).
///
/// Valid for `L_M ≥ h`; a shorter fibre (not physical) is reported at `α = 90°`
/// (`cos α = 0`, `sin α = 1`), where OpenSim instead clamps the fibre length to its minimum.
pub fn pennation(l_m: f64, l_opt: f64, alpha_opt: f64) -> Pennation {
    let height = l_opt * alpha_opt.sin();
    let along_sq = l_m * l_m - height * height;
    if l_m > 0.0 && along_sq > 0.0 {
        let along_tendon = along_sq.sqrt();
        Pennation { height, cos_alpha: along_tendon / l_m, sin_alpha: height / l_m, along_tendon }
    } else {
        Pennation { height, cos_alpha: 0.0, sin_alpha: 1.0, along_tendon: 0.0 }
    }
}

/// The fibre length `L_M = √(x² + h²)` (m) whose projection on the line of action is `x` (m),
/// for fibre height `h` (m) — the inverse of [`Pennation::along_tendon`].
pub fn fiber_length_from_projection(x: f64, height: f64) -> f64 {
    x.hypot(height)
}
