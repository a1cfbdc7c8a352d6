//! Metabolic energy rate of the muscles, as OpenSim 4.6's probes compute it:
//! [`umberger2010`] (`Umberger2010MuscleMetabolicsProbe`) and [`bhargava2004`]
//! (`Bhargava2004MuscleMetabolicsProbe`), per muscle and in total.
//!
//! ## Inputs (SI)
//! Per muscle and state ([`MuscleState`]): excitation `u` and activation `a` (0..1), fibre
//! length `L_M` (m) and velocity `v_M` (m/s, **negative when shortening**, OpenSim's
//! convention), the active fibre force `F_act = a f_L f_V F_max` and the total fibre force
//! `F_tot` (N, along the fibre; total = active + passive, the fibre damping included in
//! passive as Millard's `getPassiveFiberForce` does) and the active force–length factor `f_L`
//! at `L_M`. Per muscle ([`MuscleProperties`], [`MuscleParameters`]): `F_max` (N), `L_opt`
//! (m), the maximum contraction velocity `V_max` (L_opt/s), the muscle mass `m` (kg) and the
//! slow-twitch fibre ratio `r`.
//!
//! ## Muscle mass
//! Given (`provided_muscle_mass`), or from the volume of a muscle of specific tension `σ` and
//! density `ρ`: `m = (F_max / σ) ρ L_opt` ([`muscle_mass_kg`]), with OpenSim's defaults
//! [`SPECIFIC_TENSION_PA`] and [`MUSCLE_DENSITY_KG_PER_M3`].
//!
//! ## Output
//! For each muscle its parts ([`MuscleRates`], W): activation (and maintenance) heat,
//! shortening/lengthening heat, mechanical work rate, what the per-muscle minimum heat rate
//! adds, and their sum `Ė_i`; the basal rate `B = c M^p` of the whole body (mass `M`, kg), and
//! the total `Ė = B + Σ_i Ė_i` (W, and W/kg of `M`) ([`MetabolicRates`]).
//!
//! ## Options common to both models (OpenSim 4.6 defaults)
//! * `muscle_effort_scaling_factor` `k` (1): `a`, `u` and `F_act` enter as `k a`, `k u`, `k F_act`;
//! * `forbid_negative_total_power` (true): if a muscle's `Ḣ + Ẇ < 0` the shortening heat is
//!   raised by the deficit, so that the muscle's rate is ≥ 0 (Uchida et al. 2016); every
//!   term is computed for this test even when it is switched off;
//! * `include_negative_mechanical_work` (true): lengthening fibres do negative work;
//! * `enforce_minimum_heat_rate_per_muscle` (true): the heat rate of a muscle is at least
//!   [`MINIMUM_HEAT_RATE_W_PER_KG`] × `m` (Umberger et al. 2003, p. 104), applied only when
//!   all heat terms are on;
//! * the switches of each term, and `basal_rate_on` with `basal_coefficient` `c` (1.2 W/kg,
//!   standing, Umberger et al. 2003, p. 105) and `basal_exponent` `p` (1).
//!
//! References: Umberger, Gerritsen & Martin, *A model of human muscle energy expenditure*,
//! Comput. Methods Biomech. Biomed. Eng. 6:99–111, 2003; Umberger, *Stance and swing phase
//! costs in human walking*, J. R. Soc. Interface 7:1329–1340, 2010; Bhargava, Pandy & Anderson,
//! *A phenomenological model for estimating metabolic energy consumption in muscle
//! contraction*, J. Biomech. 37:81–88, 2004; Uchida, Hicks, Dembia & Delp, *Stretching your
//! energetic budget*, PLoS ONE 11:e0150378, 2016.

/// The [`CommonOptions`] of a settings struct that holds them as flat fields (so that a
/// settings file lists them beside the model's own, with OpenSim's property names).
macro_rules! common_options {
    ($s:expr) => {
        CommonOptions {
            basal_rate_on: $s.basal_rate_on,
            mechanical_work_rate_on: $s.mechanical_work_rate_on,
            enforce_minimum_heat_rate_per_muscle: $s.enforce_minimum_heat_rate_per_muscle,
            basal_coefficient: $s.basal_coefficient,
            basal_exponent: $s.basal_exponent,
            muscle_effort_scaling_factor: $s.muscle_effort_scaling_factor,
            include_negative_mechanical_work: $s.include_negative_mechanical_work,
            forbid_negative_total_power: $s.forbid_negative_total_power,
        }
    };
}

pub mod bhargava2004;
pub mod umberger2010;

pub use bhargava2004::Bhargava2004;
pub use umberger2010::Umberger2010;

use crate::error::FieldError;
use crate::model::{Model, ALL_MUSCLES};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Specific tension of skeletal muscle `σ` = 0.25 MPa (N/m²): OpenSim 4.6's default
/// `specific_tension` of both probes' muscle parameters, "based on mammalian muscle" (the
/// probes' documentation, opensim-core `Umberger2010MuscleMetabolicsProbe.h`).
pub const SPECIFIC_TENSION_PA: f64 = 0.25e6;

/// Density of mammalian skeletal muscle `ρ` = 1059.7 kg/m³: OpenSim 4.6's default `density`
/// (1.0597 g/cm³, Méndez & Keys, *Density and composition of mammalian muscle*, Metabolism
/// 9:184–188, 1960).
pub const MUSCLE_DENSITY_KG_PER_M3: f64 = 1059.7;

/// Slow-twitch fibre ratio of a muscle that does not give one: OpenSim's default
/// `ratio_slow_twitch_fibers`.
pub const DEFAULT_SLOW_TWITCH_RATIO: f64 = 0.5;

/// The smallest heat rate of a muscle (W per kg of muscle) when
/// `enforce_minimum_heat_rate_per_muscle` is on (Umberger et al. 2003, p. 104).
pub const MINIMUM_HEAT_RATE_W_PER_KG: f64 = 1.0;

/// `m = (F_max / σ) ρ L_opt` (kg): the mass of a muscle of cross-section `F_max / σ` (m²) and
/// length `L_opt` (m) at density `ρ` (kg/m³), in OpenSim's order of operations.
pub fn muscle_mass_kg(f_max_n: f64, l_opt_m: f64, specific_tension_pa: f64, density_kg_per_m3: f64) -> f64 {
    (f_max_n / specific_tension_pa) * density_kg_per_m3 * l_opt_m
}

/// Excitation-dependent recruitment of slow- and fast-twitch fibres (Bhargava et al. 2004):
/// `(r sin(πu/2), (1 − r)(1 − cos(πu/2)))` for slow-twitch ratio `r` and excitation `u`.
pub fn recruitment(r: f64, u: f64) -> (f64, f64) {
    let half_pi_u = std::f64::consts::FRAC_PI_2 * u;
    (r * half_pi_u.sin(), (1.0 - r) * (1.0 - half_pi_u.cos()))
}

/// One muscle's state as both models read it (OpenSim's `Muscle` getters in brackets).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleState {
    /// Excitation `u` (0..1) (`getControl`).
    pub excitation: f64,
    /// Activation `a` (0..1) (`getActivation`).
    pub activation: f64,
    /// Fibre length `L_M` (m) (`getFiberLength`).
    pub fibre_length_m: f64,
    /// Fibre velocity `v_M = dL_M/dt` (m/s, negative when shortening) (`getFiberVelocity`).
    pub fibre_velocity_m_per_s: f64,
    /// Active fibre force `a f_L f_V F_max` (N, along the fibre) (`getActiveFiberForce`).
    pub active_fibre_force_n: f64,
    /// Total fibre force: active + passive (N, along the fibre; fibre damping counts as
    /// passive) (`getFiberForce`).
    pub fibre_force_n: f64,
    /// Active force–length factor `f_L` at `L_M` (`getActiveForceLengthMultiplier`).
    pub active_force_length: f64,
}

/// What a muscle brings from the model: each may be missing (a model layer without that
/// datum); a probe that needs a missing one is an error naming it
/// ([`MetabolicsProbe::new`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleProperties {
    /// Maximum isometric force `F_max` (N).
    pub f_max_n: Option<f64>,
    /// Optimal fibre length `L_opt` (m).
    pub l_opt_m: Option<f64>,
    /// Maximum contraction velocity `V_max` in optimal fibre lengths per second (OpenSim's
    /// `max_contraction_velocity`).
    pub max_contraction_velocity_per_s: Option<f64>,
}

impl MuscleProperties {
    /// The properties of a Hill muscle: all three present (`V_max = v_max / L_opt`).
    pub(crate) fn of_hill(h: &crate::model::HillMuscle) -> Self {
        MuscleProperties {
            f_max_n: Some(h.f_max),
            l_opt_m: Some(h.l_opt),
            max_contraction_velocity_per_s: Some(h.v_max / h.l_opt),
        }
    }
}

/// One muscle's metabolic parameters, as OpenSim's `*_MetabolicMuscleParameter` (the
/// Bhargava constants are read by [`bhargava2004`] only). Every field has OpenSim 4.6's
/// default; partial JSON is allowed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MuscleParameters {
    /// Fraction of slow-twitch fibres `r` in [0, 1] (default [`DEFAULT_SLOW_TWITCH_RATIO`]).
    pub ratio_slow_twitch_fibers: f64,
    /// The muscle's mass (kg, > 0); `None` (default): `m = (F_max/σ) ρ L_opt`.
    pub provided_muscle_mass: Option<f64>,
    /// `σ` (N/m², > 0; default [`SPECIFIC_TENSION_PA`]).
    pub specific_tension: f64,
    /// `ρ` (kg/m³, > 0; default [`MUSCLE_DENSITY_KG_PER_M3`]).
    pub density: f64,
    /// Bhargava 2004: activation heat constant of slow-twitch fibres (W/kg; default
    /// [`bhargava2004::ACTIVATION_CONSTANT_SLOW_TWITCH`]).
    pub activation_constant_slow_twitch: f64,
    /// Bhargava 2004: activation heat constant of fast-twitch fibres (W/kg; default
    /// [`bhargava2004::ACTIVATION_CONSTANT_FAST_TWITCH`]).
    pub activation_constant_fast_twitch: f64,
    /// Bhargava 2004: maintenance heat constant of slow-twitch fibres (W/kg; default
    /// [`bhargava2004::MAINTENANCE_CONSTANT_SLOW_TWITCH`]).
    pub maintenance_constant_slow_twitch: f64,
    /// Bhargava 2004: maintenance heat constant of fast-twitch fibres (W/kg; default
    /// [`bhargava2004::MAINTENANCE_CONSTANT_FAST_TWITCH`]).
    pub maintenance_constant_fast_twitch: f64,
}

impl Default for MuscleParameters {
    fn default() -> Self {
        MuscleParameters {
            ratio_slow_twitch_fibers: DEFAULT_SLOW_TWITCH_RATIO,
            provided_muscle_mass: None,
            specific_tension: SPECIFIC_TENSION_PA,
            density: MUSCLE_DENSITY_KG_PER_M3,
            activation_constant_slow_twitch: bhargava2004::ACTIVATION_CONSTANT_SLOW_TWITCH,
            activation_constant_fast_twitch: bhargava2004::ACTIVATION_CONSTANT_FAST_TWITCH,
            maintenance_constant_slow_twitch: bhargava2004::MAINTENANCE_CONSTANT_SLOW_TWITCH,
            maintenance_constant_fast_twitch: bhargava2004::MAINTENANCE_CONSTANT_FAST_TWITCH,
        }
    }
}

impl MuscleParameters {
    /// Checks OpenSim's conditions (it disables the probe where this is an error): `r` in
    /// [0, 1], a provided mass > 0, `σ`, `ρ` > 0, the Bhargava constants finite and ≥ 0.
    pub fn validate(&self) -> Result<(), FieldError> {
        let r = self.ratio_slow_twitch_fibers;
        if !(0.0..=1.0).contains(&r) {
            return Err(FieldError::new("ratio_slow_twitch_fibers", format!("must be in [0, 1], got {r}")));
        }
        if let Some(m) = self.provided_muscle_mass {
            positive("provided_muscle_mass", m)?;
        }
        positive("specific_tension", self.specific_tension)?;
        positive("density", self.density)?;
        for (field, v) in [
            ("activation_constant_slow_twitch", self.activation_constant_slow_twitch),
            ("activation_constant_fast_twitch", self.activation_constant_fast_twitch),
            ("maintenance_constant_slow_twitch", self.maintenance_constant_slow_twitch),
            ("maintenance_constant_fast_twitch", self.maintenance_constant_fast_twitch),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(FieldError::new(field, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// `Err` unless `v` is finite and > 0.
pub(crate) fn positive(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("must be finite and > 0, got {v}")))
    }
}

/// `Err` unless `v` is finite.
pub(crate) fn finite(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("must be finite, got {v}")))
    }
}

/// One muscle of a probe: its name, what the model gives and its metabolic parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeMuscle {
    /// The muscle's name (reported, and named in errors).
    pub name: String,
    /// `F_max`, `L_opt`, `V_max` from the model.
    pub properties: MuscleProperties,
    /// The metabolic parameters (OpenSim's defaults when left out).
    #[serde(default)]
    pub parameters: MuscleParameters,
}

/// The options shared by both models (each model's settings hold them as flat fields, with
/// OpenSim's property names; see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommonOptions {
    /// Add the basal rate `B = c M^p` to the total (default true).
    pub basal_rate_on: bool,
    /// Include the mechanical work rate in each muscle's rate (default true).
    pub mechanical_work_rate_on: bool,
    /// Floor each muscle's heat rate at [`MINIMUM_HEAT_RATE_W_PER_KG`] × `m` (default true).
    pub enforce_minimum_heat_rate_per_muscle: bool,
    /// Basal coefficient `c` (W/kg^p; default 1.2).
    pub basal_coefficient: f64,
    /// Basal exponent `p` (default 1).
    pub basal_exponent: f64,
    /// `k`: scales activation, excitation and active fibre force (default 1).
    pub muscle_effort_scaling_factor: f64,
    /// Lengthening fibres do negative work (default true).
    pub include_negative_mechanical_work: bool,
    /// Raise the shortening heat so that each muscle's rate is ≥ 0 (default true).
    pub forbid_negative_total_power: bool,
}

/// OpenSim's `basal_coefficient` default (W/kg): standing (Umberger et al. 2003, p. 105).
pub const DEFAULT_BASAL_COEFFICIENT: f64 = 1.2;

impl CommonOptions {
    /// The numbers finite; `c` and `k` ≥ 0.
    pub fn validate(&self) -> Result<(), FieldError> {
        finite("basal_exponent", self.basal_exponent)?;
        for (field, v) in [
            ("basal_coefficient", self.basal_coefficient),
            ("muscle_effort_scaling_factor", self.muscle_effort_scaling_factor),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(FieldError::new(field, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        Ok(())
    }

    /// `B = c M^p` (W) for a body of mass `M` (kg) when `basal_rate_on`, else 0.
    pub fn basal_w(&self, body_mass_kg: f64) -> f64 {
        if self.basal_rate_on {
            self.basal_coefficient * body_mass_kg.powf(self.basal_exponent)
        } else {
            0.0
        }
    }
}

/// Which metabolic model, with its settings (`"model": "umberger2010" | "bhargava2004"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum MetabolicModel {
    /// OpenSim's `Umberger2010MuscleMetabolicsProbe`.
    Umberger2010(Umberger2010),
    /// OpenSim's `Bhargava2004MuscleMetabolicsProbe`.
    Bhargava2004(Bhargava2004),
}

impl Default for MetabolicModel {
    /// Umberger 2010 with OpenSim 4.6's defaults.
    fn default() -> Self {
        MetabolicModel::Umberger2010(Umberger2010::default())
    }
}

impl MetabolicModel {
    /// The model's name as written in files (`umberger2010`, `bhargava2004`).
    pub fn name(&self) -> &'static str {
        match self {
            MetabolicModel::Umberger2010(_) => "umberger2010",
            MetabolicModel::Bhargava2004(_) => "bhargava2004",
        }
    }

    /// The settings' own checks.
    pub fn validate(&self) -> Result<(), FieldError> {
        match self {
            MetabolicModel::Umberger2010(s) => s.validate(),
            MetabolicModel::Bhargava2004(s) => s.validate(),
        }
    }

    /// The options shared by both models.
    pub fn common(&self) -> CommonOptions {
        match self {
            MetabolicModel::Umberger2010(s) => s.common(),
            MetabolicModel::Bhargava2004(s) => s.common(),
        }
    }
}

/// One muscle's metabolic rate, by part (W). The parts are each term's contribution to the
/// muscle's rate (0 for a term switched off), so
/// `total_w = activation_maintenance_w + shortening_w + work_w + minimum_heat_w`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MuscleRates {
    /// Activation and maintenance heat: Umberger's `Ḣ_AM m`; Bhargava's `Ȧ + Ṁ`.
    pub activation_maintenance_w: f64,
    /// Bhargava 2004's maintenance heat `Ṁ` (included in `activation_maintenance_w`); 0 for
    /// Umberger 2010, whose activation and maintenance heat is one term.
    pub maintenance_w: f64,
    /// Shortening/lengthening heat, raised by `forbid_negative_total_power` where it acts.
    pub shortening_w: f64,
    /// Mechanical work rate of the contractile element `−F_act v_M` (W).
    pub work_w: f64,
    /// What `enforce_minimum_heat_rate_per_muscle` adds to the heat (≥ 0).
    pub minimum_heat_w: f64,
    /// The muscle's rate `Ė_i` (W), as the probe reports it.
    pub total_w: f64,
}

/// The metabolic rate of a set of muscles and the whole body at one state.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MetabolicRates {
    /// Per muscle, in the probe's order.
    pub muscles: Vec<MuscleRates>,
    /// Basal rate `B` (W; 0 when off).
    pub basal_w: f64,
    /// `Ė = B + Σ_i Ė_i` (W).
    pub total_w: f64,
    /// `Ė / M` (W per kg of body mass).
    pub total_w_per_kg: f64,
}

/// Muscles resolved for one model, with their parameters checked.
#[derive(Clone, Debug, PartialEq)]
enum ProbeKind {
    Umberger2010(Umberger2010, Vec<umberger2010::Muscle>),
    Bhargava2004(Bhargava2004, Vec<bhargava2004::Muscle>),
}

/// A metabolic probe on a set of muscles of a body of mass `M`: the model with its settings
/// and each muscle's parameters, checked once ([`MetabolicsProbe::new`]); then
/// [`MetabolicsProbe::evaluate_into`] at any number of states, without allocating.
#[derive(Clone, Debug, PartialEq)]
pub struct MetabolicsProbe {
    kind: ProbeKind,
    names: Vec<String>,
    body_mass_kg: f64,
}

impl MetabolicsProbe {
    /// The probe of `model` on `muscles` for a body of mass `body_mass_kg` (kg, > 0).
    /// Errors (as OpenSim's checks, which disable the probe): invalid settings, a muscle with
    /// invalid parameters (field `muscles.<name>.<parameter>`), and a muscle that lacks what
    /// the model needs (field `muscles.<name>`, naming the missing properties: Umberger needs
    /// `L_opt` and `V_max`, Bhargava `F_max` and `L_opt`, both `F_max` and `L_opt` for a
    /// mass that is not provided).
    pub fn new(model: &MetabolicModel, muscles: &[ProbeMuscle], body_mass_kg: f64) -> Result<Self, FieldError> {
        model.validate()?;
        positive("body_mass", body_mass_kg)?;
        let prefix = |m: &ProbeMuscle| format!("muscles.{}", m.name);
        for m in muscles {
            m.parameters.validate().map_err(|e| e.within(&prefix(m)))?;
        }
        let kind = match model {
            MetabolicModel::Umberger2010(s) => ProbeKind::Umberger2010(
                *s,
                muscles
                    .iter()
                    .map(|m| umberger2010::Muscle::resolve(&prefix(m), &m.properties, &m.parameters))
                    .collect::<Result<_, _>>()?,
            ),
            MetabolicModel::Bhargava2004(s) => ProbeKind::Bhargava2004(
                s.clone(),
                muscles
                    .iter()
                    .map(|m| bhargava2004::Muscle::resolve(&prefix(m), &m.properties, &m.parameters))
                    .collect::<Result<_, _>>()?,
            ),
        };
        Ok(MetabolicsProbe { kind, names: muscles.iter().map(|m| m.name.clone()).collect(), body_mass_kg })
    }

    /// The probe of `model` on every muscle of `model` (in its order), for the model's mass
    /// (the sum of its bodies'), each muscle's `F_max`, `L_opt` and `V_max` from its Hill
    /// parameters and its metabolic parameters from `parameters`: by name, else the entry
    /// [`ALL_MUSCLES`] (`*`), else OpenSim's defaults (a named entry replaces `*` whole). An
    /// entry naming no muscle of the model is an error (field `parameters.<name>`).
    pub fn for_model(
        model: &MetabolicModel,
        m: &Model,
        parameters: &BTreeMap<String, MuscleParameters>,
    ) -> Result<Self, FieldError> {
        if let Some(name) = parameters.keys().find(|k| *k != ALL_MUSCLES && m.muscle_index(k).is_none()) {
            return Err(FieldError::new(format!("parameters.{name}"), "no muscle of this name in the model"));
        }
        let fallback = parameters.get(ALL_MUSCLES).copied().unwrap_or_default();
        let muscles: Vec<ProbeMuscle> = m
            .muscles
            .iter()
            .map(|mu| ProbeMuscle {
                name: mu.name.clone(),
                properties: MuscleProperties::of_hill(&mu.hill),
                parameters: parameters.get(&mu.name).copied().unwrap_or(fallback),
            })
            .collect();
        MetabolicsProbe::new(model, &muscles, m.tree.total_mass())
    }

    /// The muscles' names, in order.
    pub fn muscle_names(&self) -> &[String] {
        &self.names
    }

    /// The body mass `M` (kg).
    pub fn body_mass_kg(&self) -> f64 {
        self.body_mass_kg
    }

    /// The mass `m` (kg) of each muscle as the probe uses it.
    pub fn muscle_masses_kg(&self) -> Vec<f64> {
        match &self.kind {
            ProbeKind::Umberger2010(_, ms) => ms.iter().map(|m| m.mass_kg).collect(),
            ProbeKind::Bhargava2004(_, ms) => ms.iter().map(|m| m.mass_kg).collect(),
        }
    }

    /// A result sized for this probe.
    pub fn rates(&self) -> MetabolicRates {
        MetabolicRates { muscles: vec![MuscleRates::default(); self.names.len()], ..MetabolicRates::default() }
    }

    /// The rates at `states` (one per muscle, in order) into `out` (sized by
    /// [`MetabolicsProbe::rates`]; resized if not).
    ///
    /// # Panics
    /// If `states` does not hold one state per muscle.
    pub fn evaluate_into(&self, states: &[MuscleState], out: &mut MetabolicRates) {
        assert_eq!(states.len(), self.names.len(), "one muscle state per probe muscle");
        out.muscles.resize(self.names.len(), MuscleRates::default());
        let common = match &self.kind {
            ProbeKind::Umberger2010(s, ms) => {
                for ((m, x), r) in ms.iter().zip(states).zip(&mut out.muscles) {
                    *r = s.muscle_rates(m, x);
                }
                s.common()
            }
            ProbeKind::Bhargava2004(s, ms) => {
                for ((m, x), r) in ms.iter().zip(states).zip(&mut out.muscles) {
                    *r = s.muscle_rates(m, x);
                }
                s.common()
            }
        };
        out.basal_w = common.basal_w(self.body_mass_kg);
        out.total_w = out.muscles.iter().fold(out.basal_w, |acc, r| acc + r.total_w);
        out.total_w_per_kg = out.total_w / self.body_mass_kg;
    }

    /// [`MetabolicsProbe::evaluate_into`] into a new result.
    pub fn evaluate(&self, states: &[MuscleState]) -> MetabolicRates {
        let mut out = self.rates();
        self.evaluate_into(states, &mut out);
        out
    }
}

/// What resolving a muscle for a model collects: the properties it lacks, and the first
/// invalid value.
pub(crate) struct Resolver<'a> {
    prefix: &'a str,
    model: &'static str,
    missing: Vec<&'static str>,
    invalid: Option<FieldError>,
}

impl<'a> Resolver<'a> {
    /// For the muscle at field path `prefix` (e.g. `muscles.soleus_r`) and `model`'s name.
    pub(crate) fn new(prefix: &'a str, model: &'static str) -> Self {
        Resolver { prefix, model, missing: Vec::new(), invalid: None }
    }

    /// The property `name` (finite, > 0), recorded as missing when absent.
    pub(crate) fn property(&mut self, name: &'static str, v: Option<f64>) -> f64 {
        match v {
            Some(x) => {
                if self.invalid.is_none() {
                    self.invalid = positive(name, x).err().map(|e| e.within(self.prefix));
                }
                x
            }
            None => {
                if !self.missing.contains(&name) {
                    self.missing.push(name);
                }
                f64::NAN
            }
        }
    }

    /// The muscle's mass (kg): the provided one, or `(F_max/σ) ρ L_opt`.
    pub(crate) fn mass(&mut self, p: &MuscleProperties, q: &MuscleParameters) -> f64 {
        match q.provided_muscle_mass {
            Some(m) => m,
            None => {
                let f = self.property("f_max", p.f_max_n);
                let l = self.property("l_opt", p.l_opt_m);
                muscle_mass_kg(f, l, q.specific_tension, q.density)
            }
        }
    }

    /// `Ok` when nothing is missing or invalid; otherwise the error: missing properties
    /// first (field = the muscle, the reason naming them), then an invalid value.
    pub(crate) fn finish(self) -> Result<(), FieldError> {
        if !self.missing.is_empty() {
            return Err(FieldError::new(
                self.prefix,
                format!(
                    "the {} metabolic model needs {}, which this muscle does not have",
                    self.model,
                    self.missing.join(", ")
                ),
            ));
        }
        self.invalid.map_or(Ok(()), Err)
    }
}
