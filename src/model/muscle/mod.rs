//! The muscle contract: everything the controller, the bounds, the initial state and the
//! reports need of a musculotendon unit, as one API on [`HillMuscle`], whatever its curve
//! family.
//!
//! ## Variables (SI)
//! * `S` — tendon (series-element) length (m), the muscle's state;
//! * `x = L_MT − S` — the contractile element's length *along the line of action* (m): the
//!   fibre length itself when the family has no pennation, `L_M cos α` otherwise;
//! * `u = −dx/dt` — the shortening rate along the line (m/s, positive when shortening), the
//!   control input: `Ṡ = dL_MT/dt + u`;
//! * `Φ(S)` — tendon force (N), `Φ′(S)` its slope (N/m), `Φ⁻¹` its inverse;
//! * `f_L`, `F_PE`, `f_V` — active force–length factor, passive fibre force (N) and
//!   force–velocity factor at the state.
//!
//! The fibre's force balance `Φ = (a F_max f_L f_V + F_PE) cos α` gives the activation the
//! motion needs, `a = (Φ / cos α − F_PE) / (F_max f_L f_V) = z / f_V` with the isometric
//! normalised force `z` ([`HillMuscle::normalised_active_force`]).
//!
//! A family is chosen by data ([`CurveFamily`], the `model` field of the problem file); its
//! equations live in its own file ([`authors`], and for OpenSim's families
//! [`crate::model::curves`] behind [`opensim`], which adds pennation). Adding a family means one variant of
//! [`Curves`] and one arm in each `match` below; callers never change.

pub mod authors;
pub mod opensim;

pub use authors::AuthorsCurves;
pub use authors::ParallelElement;
pub use opensim::{OpenSimCurves, OpenSimFamily};
use serde::{Deserialize, Serialize};

/// Which curve family a muscle uses (`muscle_defaults.model`, `muscles[].model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CurveFamily {
    /// The authors' group's curves (model-shoulder.md): quadratic tendon, Gaussian
    /// force–length, Hill/Katz force–velocity, optional Kistemaker parallel element; no
    /// pennation. The paper's experiment.
    #[default]
    Authors,
    /// OpenSim's `Thelen2003Muscle` curves with pennation ([`crate::model::curves::thelen2003`]).
    Thelen2003,
    /// OpenSim's `DeGrooteFregly2016Muscle` curves with pennation
    /// ([`crate::model::curves::degroote2016`]).
    #[serde(rename = "degroote2016")]
    DeGroote2016,
    /// OpenSim's `Millard2012EquilibriumMuscle` curves with pennation and fibre damping
    /// ([`crate::model::curves::millard2012`]).
    Millard2012,
    /// OpenSim's `Schutte1993Muscle_Deprecated`: the muscle's own spline curves, a damped
    /// Hill force–velocity relation, pennation ([`crate::model::curves::schutte1993`]).
    Schutte1993,
}

impl CurveFamily {
    /// Name as written in problem files.
    pub fn name(self) -> &'static str {
        match self {
            CurveFamily::Authors => "authors",
            CurveFamily::Thelen2003 => "thelen2003",
            CurveFamily::DeGroote2016 => "degroote2016",
            CurveFamily::Millard2012 => "millard2012",
            CurveFamily::Schutte1993 => "schutte1993",
        }
    }
}

/// The curves and curve constants of one muscle, by family.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Curves {
    /// See [`authors`].
    Authors(AuthorsCurves),
    /// One of OpenSim's families, see [`opensim`].
    OpenSim(OpenSimCurves),
}

/// One musculotendon unit: its parameters and curves. All callers use its methods (the
/// contract), never the family's formulas.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HillMuscle {
    /// Maximum isometric force `F_max` (N).
    pub f_max: f64,
    /// Optimal fibre length `L_opt` (m).
    pub l_opt: f64,
    /// Tendon slack length `L_slack` (m).
    pub l_slack: f64,
    /// Maximum shortening velocity `V_m` (m/s).
    pub v_max: f64,
    /// The curve family and its constants.
    pub curves: Curves,
}

/// What the activation bounds of one muscle state need of its fibre
/// ([`HillMuscle::active_demand`]): the isometric-normalised active force `z`, the active
/// force–length factor `f_L` and `cos α` at the state's contractile length.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ActiveDemand {
    /// `z = (Φ/cos α − F_PE)/(F_max f_L)`.
    pub(crate) z: f64,
    f_l: f64,
    cos: f64,
}

impl HillMuscle {
    /// The family.
    pub fn family(&self) -> CurveFamily {
        match &self.curves {
            Curves::Authors(_) => CurveFamily::Authors,
            Curves::OpenSim(o) => match o.family {
                OpenSimFamily::Thelen2003(_) => CurveFamily::Thelen2003,
                OpenSimFamily::DeGroote2016(_) => CurveFamily::DeGroote2016,
                OpenSimFamily::Millard2012(_) => CurveFamily::Millard2012,
                OpenSimFamily::Schutte1993(_) => CurveFamily::Schutte1993,
            },
        }
    }

    /// The `authors` family's constants, if this muscle uses that family.
    pub fn authors(&self) -> Option<&AuthorsCurves> {
        match &self.curves {
            Curves::Authors(c) => Some(c),
            Curves::OpenSim(_) => None,
        }
    }

    /// Tendon force `Φ(S)` (N) at tendon length `s` (m).
    pub fn force(&self, s: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.tendon_force(self, s),
            Curves::OpenSim(o) => o.tendon_force(self, s),
        }
    }

    /// `Φ′(S) = dΦ/dS` (N/m); zero for a slack tendon.
    pub fn force_slope(&self, s: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.tendon_force_slope(self, s),
            Curves::OpenSim(o) => o.tendon_force_slope(self, s),
        }
    }

    /// `(Φ(S), Φ′(S))` (N, N/m): [`HillMuscle::force`] and [`HillMuscle::force_slope`] at
    /// tendon length `s` (m) together (one curve inversion for Millard's tendon).
    pub fn force_and_slope(&self, s: f64) -> (f64, f64) {
        match &self.curves {
            Curves::Authors(c) => (c.tendon_force(self, s), c.tendon_force_slope(self, s)),
            Curves::OpenSim(o) => o.tendon_force_and_slope(self, s),
        }
    }

    /// Inverse tendon curve: the tendon length (m) at which the force is `phi` (N, clamped
    /// at 0).
    pub fn tendon_length(&self, phi: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.tendon_length(self, phi),
            Curves::OpenSim(o) => o.tendon_length(self, phi),
        }
    }

    /// Active force–length factor `f_L` (dimensionless, in (0, 1]) at contractile length `x`
    /// along the line (m).
    pub fn force_length(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.force_length(self, x),
            Curves::OpenSim(o) => o.force_length(self, x),
        }
    }

    /// Passive fibre force `F_PE` (N) at contractile length `x` (m); zero when the family's
    /// parallel element is off.
    pub fn parallel_force(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.parallel_force(self, x),
            Curves::OpenSim(o) => o.parallel_force(self, x),
        }
    }

    /// Fibre length `L_M` (m) at contractile length `x` along the line: `x` without
    /// pennation, `√(x² + h²)` at constant thickness `h = L_opt sin α_opt` for OpenSim's
    /// families.
    pub(crate) fn fibre_length(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => x,
            Curves::OpenSim(o) => o.fibre_length(self, x),
        }
    }

    /// Fibre damping `β` (OpenSim's `fiber_damping`: a passive force `β ṽ F_max` along the
    /// fibre, `ṽ = v_M / V_max`); 0 for the families without it.
    pub(crate) fn fibre_damping(&self) -> f64 {
        match &self.curves {
            Curves::Authors(_) => 0.0,
            Curves::OpenSim(o) => o.curves().fiber_damping(),
        }
    }

    /// The fibre at contractile length `x` (m) lengthening along the line at `x_rate` (m/s),
    /// each quantity computed once: `[L_M (m), cos α, f_L, f_V at u = −ẋ, F_PE (N)]`, the
    /// values [`HillMuscle::fibre_length`], [`HillMuscle::cos_pennation`],
    /// [`HillMuscle::force_length`], [`HillMuscle::force_velocity`] and
    /// [`HillMuscle::parallel_force`] give one by one.
    pub(crate) fn fibre_at(&self, x: f64, x_rate: f64) -> [f64; 5] {
        match &self.curves {
            Curves::Authors(c) => {
                [x, 1.0, c.force_length(self, x), c.force_velocity(self, -x_rate), c.parallel_force(self, x)]
            }
            Curves::OpenSim(o) => o.fibre_at(self, x, x_rate),
        }
    }

    /// `cos α` of the fibre at contractile length `x` (1 without pennation).
    pub fn cos_pennation(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => 1.0,
            Curves::OpenSim(o) => o.cos_pennation(self, x),
        }
    }

    /// Force–velocity factor `f_V` at shortening rate `u` (m/s) and contractile length `x`
    /// (m): strictly decreasing in `u`, `f_V(0) = 1`, zero at the maximum shortening rate
    /// (Thelen 2003: at full activation; its speed scales with activation, which
    /// [`HillMuscle::activation`] and [`HillMuscle::rate_at_activation`] take into account).
    pub fn force_velocity(&self, u: f64, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.force_velocity(self, u),
            Curves::OpenSim(o) => o.force_velocity(self, u, x),
        }
    }

    /// Inverse force–velocity: the shortening rate `u` (m/s) at which `f_V = g` at
    /// contractile length `x`; for `authors` `+∞` beyond the shortening branch and `−∞` at or
    /// above the eccentric plateau (`HillMuscle::max_eccentric_factor`); for OpenSim's
    /// families the inverse of each family's extended curve (see [`crate::model::curves`]).
    pub fn force_velocity_inverse(&self, g: f64, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(c) => c.force_velocity_inverse(self, g),
            Curves::OpenSim(o) => o.force_velocity_inverse(self, g, x),
        }
    }

    /// The largest shortening rate along the line (m/s) at contractile length `x`: where
    /// `f_V` reaches 0.
    pub fn max_shortening_rate(&self, x: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => self.v_max,
            Curves::OpenSim(o) => o.max_shortening_rate(self, x),
        }
    }

    /// The family's floor on activation (OpenSim's `minimum_activation`; 0 for `authors`).
    pub fn minimum_activation(&self) -> f64 {
        match &self.curves {
            Curves::Authors(_) => 0.0,
            Curves::OpenSim(o) => o.curves().minimum_activation(),
        }
    }

    /// The isometric-normalised force `z = (Φ/cos α − F_PE)/(F_max f_L)` at contractile
    /// length `x`, so that `a = z / f_V(u)`.
    pub fn normalised_active_force(&self, phi: f64, x: f64) -> f64 {
        self.active_demand(phi, x).z
    }

    /// The fibre's share of tendon force `phi` (N) at contractile length `x` (m), computed
    /// once for the several activation bounds at that state (the rate bounds): `z` as
    /// [`HillMuscle::normalised_active_force`], with the `f_L` and `cos α` it was made of.
    pub(crate) fn active_demand(&self, phi: f64, x: f64) -> ActiveDemand {
        let (f_l, cos, f_pe) = match &self.curves {
            Curves::Authors(c) => (c.force_length(self, x), 1.0, c.parallel_force(self, x)),
            Curves::OpenSim(o) => o.fibre_forces(self, x),
        };
        ActiveDemand { z: (phi / cos - f_pe) / (self.f_max * f_l), f_l, cos }
    }

    /// The activation needed to produce tendon force `phi` (N) at contractile length `x` (m)
    /// while shortening at `u` (m/s): `a = (Φ/cos α − F_PE)/(F_max f_L f_V)`, less the fibre
    /// damping's share where the family has one; for Thelen 2003 the root of
    /// `a f_V(ṽ; a) = z` (its force–velocity curve depends on activation).
    pub fn activation(&self, phi: f64, x: f64, u: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => {
                (phi / self.cos_pennation(x) - self.parallel_force(x))
                    / (self.f_max * self.force_length(x) * self.force_velocity(u, x))
            }
            Curves::OpenSim(o) => o.activation(self, phi, x, u),
        }
    }

    /// The shortening rate `u` (m/s) at which [`HillMuscle::activation`] equals `a` (> 0) for
    /// tendon force `phi` at contractile length `x`; `activation` grows with `u`, so
    /// `a ≤ a_max ⇔ u ≤ rate_at_activation(a_max)`. For `authors` this is
    /// `g⁻¹(z/a)` with `z` = [`HillMuscle::normalised_active_force`].
    pub fn rate_at_activation(&self, phi: f64, x: f64, a: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => self.force_velocity_inverse(self.normalised_active_force(phi, x) / a, x),
            Curves::OpenSim(o) => o.rate_at_activation(self, phi, x, a),
        }
    }

    /// [`HillMuscle::rate_at_activation`] from the state's [`ActiveDemand`] at contractile
    /// length `x` (the rate bounds need it at two activations): the same value, without
    /// evaluating the force–length curves again.
    pub(crate) fn rate_at_activation_given(&self, d: &ActiveDemand, x: f64, a: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => self.force_velocity_inverse(d.z / a, x),
            Curves::OpenSim(o) => o.rate_at_activation_from(self, d.z, d.f_l, d.cos, a),
        }
    }

    /// [`HillMuscle::max_shortening_rate`] from the `cos α` of an [`ActiveDemand`] at the same
    /// contractile length.
    pub(crate) fn max_shortening_rate_given(&self, d: &ActiveDemand) -> f64 {
        match &self.curves {
            Curves::Authors(_) => self.v_max,
            Curves::OpenSim(_) => self.v_max / d.cos,
        }
    }

    /// The tendon force (N) the muscle produces at activation `a`, contractile length `x` (m)
    /// and shortening rate `u` (m/s): the force balance `Φ = (a F_max f_L f_V + F_PE) cos α`
    /// (plus the fibre damping where the family has one), which [`HillMuscle::activation`]
    /// inverts. At `a = 0` it is what the muscle carries passively, the least tension it can
    /// have at that length and rate without a negative activation.
    pub fn force_at_activation(&self, a: f64, x: f64, u: f64) -> f64 {
        match &self.curves {
            Curves::Authors(_) => {
                a * self.f_max * self.force_length(x) * self.force_velocity(u, x) + self.parallel_force(x)
            }
            Curves::OpenSim(o) => o.force_at_activation(self, a, x, u),
        }
    }

    /// Whether the muscle's force at `a = 0` is zero at every length and rate: no parallel
    /// element and no fibre damping (the `authors` family without its optional element).
    pub(crate) fn is_slack_when_inactive(&self) -> bool {
        match &self.curves {
            Curves::Authors(c) => c.parallel.is_none(),
            Curves::OpenSim(_) => false,
        }
    }

    /// The largest tendon force (N) the muscle holds at rest (`u = 0`) at contractile length
    /// `x` with activation `a_max`: `(a_max F_max f_L + F_PE) cos α`.
    pub(crate) fn force_cap(&self, x: f64, a_max: f64) -> f64 {
        (a_max * self.f_max * self.force_length(x) + self.parallel_force(x)) * self.cos_pennation(x)
    }

    /// This muscle with its capacity scaled by `s`: `F_max ← s F_max` (a weakened or injured
    /// muscle; the normalised curves are unchanged, so the tendon reaches the smaller `F_max`
    /// at the same strain).
    pub fn with_capacity(&self, s: f64) -> HillMuscle {
        HillMuscle { f_max: self.f_max * s, ..self.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::curves::{DeGroote2016, Thelen2003};

    /// One muscle of each family (authors with its parallel element, OpenSim's pennated).
    fn muscles() -> Vec<HillMuscle> {
        let opensim = |family, deg: f64| HillMuscle {
            f_max: 1000.0,
            l_opt: 0.1,
            l_slack: 0.12,
            v_max: 1.0,
            curves: Curves::OpenSim(OpenSimCurves { family, pennation_rad: deg.to_radians() }),
        };
        vec![
            HillMuscle {
                f_max: 800.0,
                l_opt: 0.09,
                l_slack: 0.05,
                v_max: 0.9,
                curves: Curves::Authors(AuthorsCurves {
                    parallel: Some(ParallelElement::default()),
                    ..AuthorsCurves::default()
                }),
            },
            opensim(OpenSimFamily::Thelen2003(Thelen2003::default()), 22.0),
            opensim(OpenSimFamily::DeGroote2016(DeGroote2016 { fiber_damping: 0.05, ..DeGroote2016::default() }), 15.0),
            opensim(OpenSimFamily::Millard2012(Box::default()), 27.0),
        ]
    }

    /// The rate bounds' and the metabolics' fused accessors give, bit for bit, what the
    /// one-quantity methods give (they are an evaluation order, not another formula).
    #[test]
    fn fused_fibre_accessors_equal_the_single_quantities() {
        let bits = |v: f64| v.to_bits();
        for m in muscles() {
            for k in 0..=40 {
                let x = m.l_opt * (0.3 + 1.4 * k as f64 / 40.0);
                for phi in [0.0, 0.3 * m.f_max, 0.9 * m.f_max] {
                    let d = m.active_demand(phi, x);
                    assert_eq!(bits(d.z), bits(m.normalised_active_force(phi, x)));
                    assert_eq!(bits(m.max_shortening_rate_given(&d)), bits(m.max_shortening_rate(x)));
                    for a in [0.02, 0.5, 1.0] {
                        let (fused, alone) = (m.rate_at_activation_given(&d, x, a), m.rate_at_activation(phi, x, a));
                        assert!(bits(fused) == bits(alone) || fused.is_nan() && alone.is_nan(), "{x} {phi} {a}");
                    }
                }
                for x_rate in [-0.5 * m.v_max, 0.0, 0.2 * m.v_max] {
                    let [l_m, cos, f_l, f_v, f_pe] = m.fibre_at(x, x_rate);
                    assert_eq!(bits(l_m), bits(m.fibre_length(x)));
                    assert_eq!(bits(cos), bits(m.cos_pennation(x)));
                    assert_eq!(bits(f_l), bits(m.force_length(x)));
                    assert_eq!(bits(f_v), bits(m.force_velocity(-x_rate, x)));
                    assert_eq!(bits(f_pe), bits(m.parallel_force(x)));
                }
            }
        }
    }
}
