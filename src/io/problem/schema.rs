//! The JSON problem-file schema (serde types only). Unknown fields are errors everywhere.
//! [`super::Problem::from_file`] converts these into validated model and settings types.
//! The README's "Problem format" section documents every field with its unit.

use crate::control::ControllerSettings;
use crate::model::curves::{DeGroote2016, Millard2012Params, Schutte1993Params, Thelen2003};
use crate::model::path::wrap::Quadrant;
use crate::model::{CurveFamily, FunctionSpec, JointKind, ParallelElement};
use crate::resolver::ResolverSettings;
use crate::sim::{InitialPosture, SimulationSettings};
use crate::static_opt::StaticOptSettings;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A whole problem file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// Short name, used in output folder names.
    pub name: String,
    /// Free text (sources of the data).
    #[serde(default)]
    pub description: String,
    /// Gravitational acceleration in the world frame (m/s²).
    pub gravity: [f64; 3],
    /// Joints, each after its parent (a kinematic tree).
    pub joints: Vec<JointSpec>,
    /// The coordinates, in the order of `q` (coupled ones are not in `q`); default: one per
    /// moving joint, named after it, in joint order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub coordinates: Vec<CoordinateSpec>,
    /// Rigid bodies, each fixed to one joint frame.
    pub bodies: Vec<BodySpec>,
    /// Curve constants shared by all muscles (each may be overridden per muscle).
    #[serde(default)]
    pub muscle_defaults: MuscleDefaults,
    /// The muscles.
    pub muscles: Vec<MuscleSpec>,
    /// Backstepping gains.
    #[serde(default)]
    pub controller: ControllerSettings,
    /// Desired motion.
    pub reference: ReferenceSpec,
    /// Initial posture (the model starts at rest).
    #[serde(default)]
    pub initial_state: InitialPosture,
    /// Redundancy resolution.
    #[serde(default)]
    pub resolver: ResolverSettings,
    /// Integration settings.
    #[serde(default)]
    pub simulation: SimulationSettings,
    /// Static optimisation (initial state, reports, the effort resolver's target).
    #[serde(default)]
    pub static_optimization: StaticOptSettings,
    /// External loads: a machine acting on the body ([`crate::model::loads`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub loads: Vec<crate::io::loads::LoadSpec>,
    /// Actuators other than muscles (OpenSim's `CoordinateActuator`, `PointActuator`,
    /// `TorqueActuator`; [`crate::model::actuators`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actuators: Vec<crate::io::actuators::ActuatorSpec>,
    /// An OpenSim ExternalLoads file (ground reactions; relative to the problem file): its
    /// `ExternalForce`s join `loads` ([`crate::io::external_loads`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub external_loads: Option<PathBuf>,
    /// Low-pass the ExternalLoads' data at this cut-off (Hz) before the splines (default: as
    /// measured, as OpenSim does); the choice a closed loop needs for a smooth `τ̇_ext`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub external_loads_lowpass_hz: Option<f64>,
    /// The joints as their model names them, each between a parent and a child body with a
    /// frame in each (an OpenSim joint, which `joints` splits into elementary axes): where
    /// joint reactions are reported. Default: every entry of `joints` as its own joint.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joint_frames: Vec<JointFrameSpec>,
}

/// A joint between two bodies, as a joint-reaction analysis names it (OpenSim's `Joint`: its
/// parent frame F fixed in the parent body, its child frame M fixed in the child body).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointFrameSpec {
    /// The joint's name (unique among `joint_frames`).
    pub name: String,
    /// The parent body (`ground` or a body name).
    pub parent: String,
    /// The child body (a body name).
    pub child: String,
    /// The frame F in the parent body: origin (m) and body-fixed X-Y-Z orientation (rad).
    #[serde(default)]
    pub parent_offset: OffsetSpec,
    /// The frame M in the child body: origin (m) and body-fixed X-Y-Z orientation (rad).
    #[serde(default)]
    pub child_offset: OffsetSpec,
}

/// A frame fixed in a body: origin and orientation in the body frame.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetSpec {
    /// Origin in the body frame (m).
    #[serde(default)]
    pub translation: [f64; 3],
    /// Body-fixed X-Y-Z rotations (rad), OpenSim's `orientation`.
    #[serde(default)]
    pub orientation: [f64; 3],
}

/// One joint of the kinematic tree.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Unique name (also the name of its coordinate).
    pub name: String,
    /// `revolute` (default), `prismatic` or `fixed`.
    #[serde(default)]
    pub kind: JointKind,
    /// The body this joint hangs from (`ground` or a body name); default: the previous joint's
    /// frame (ground for the first joint), so a list of joints is a serial chain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<String>,
    /// Frame origin in the parent frame at q = 0 (m): in the named parent body's frame, or in
    /// the previous joint's frame by default.
    pub origin: [f64; 3],
    /// Fixed orientation of the joint frame in its parent frame: body-fixed X-Y-Z rotations
    /// (rad, as OpenSim's `orientation`); default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<[f64; 3]>,
    /// Rotation (revolute) or sliding (prismatic) axis in the joint frame (normalised on load;
    /// must be non-zero); not used by fixed joints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    /// The coordinate that drives the joint, when it is not the joint's own (named after
    /// the joint): one of `coordinates`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// Joint value (rad or m) as a function of the coordinate; default the identity. A
    /// `constant` function makes the joint a fixed displacement with no coordinate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub function: Option<FunctionSpec>,
}

/// One generalized coordinate.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinateSpec {
    /// Unique name (OpenSim's coordinate name for an imported model).
    pub name: String,
    /// Range `[lo, hi]` (rad or m), for validation and random states; informational.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    /// Default value (rad or m); informational.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default: Option<f64>,
    /// Makes this a dependent coordinate, `value = function(independent)`, not part of `q`
    /// (OpenSim's `CoordinateCouplerConstraint`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coupled: Option<CoupledSpec>,
}

/// A dependent coordinate's law.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoupledSpec {
    /// The independent coordinate (one not coupled itself).
    pub independent: String,
    /// `dependent = function(independent)`.
    pub function: FunctionSpec,
}

/// Inertia tensor entries about the COM, body frame (kg·m²); products are tensor entries
/// (OpenSim convention): `I = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaSpec {
    /// kg·m².
    pub ixx: f64,
    /// kg·m².
    pub iyy: f64,
    /// kg·m².
    pub izz: f64,
    /// kg·m².
    #[serde(default)]
    pub ixy: f64,
    /// kg·m².
    #[serde(default)]
    pub ixz: f64,
    /// kg·m².
    #[serde(default)]
    pub iyz: f64,
}

/// A rigid body.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Unique name (not `ground`).
    pub name: String,
    /// Name of the joint whose frame carries the body.
    pub joint: String,
    /// Body-frame origin in the joint frame (m).
    #[serde(default)]
    pub origin: [f64; 3],
    /// Orientation of the body frame in the joint frame: body-fixed X-Y-Z rotations (rad);
    /// default: axes parallel to the joint frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<[f64; 3]>,
    /// Mass (kg, > 0; 0 for a massless frame).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// Inertia about the COM (kg·m², positive semidefinite).
    pub inertia: InertiaSpec,
    /// Wrapping obstacles fixed to this body.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrap_objects: Vec<WrapObjectSpec>,
}

/// The shape of a wrapping obstacle, in its own frame.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum WrapShapeSpec {
    /// A cylinder along its z axis, centred on its origin.
    Cylinder {
        /// m.
        radius: f64,
        /// m.
        length: f64,
    },
    /// A sphere about its origin.
    Sphere {
        /// m.
        radius: f64,
    },
    /// An ellipsoid with semi-axes along x, y, z.
    Ellipsoid {
        /// Semi-axes (m).
        dimensions: [f64; 3],
    },
}

/// A wrapping obstacle (OpenSim's `WrapObject`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrapObjectSpec {
    /// Unique name among the model's wrap objects.
    pub name: String,
    /// Shape and size.
    pub shape: WrapShapeSpec,
    /// Origin in the body frame (m).
    #[serde(default)]
    pub translation: [f64; 3],
    /// Orientation in the body frame: body-fixed X-Y-Z rotations (rad).
    #[serde(default)]
    pub xyz_body_rotation: [f64; 3],
    /// Side the path may wrap on: `all`, `+x`, `-x`, `+y`, `-y`, `+z`, `-z`.
    #[serde(default)]
    pub quadrant: Quadrant,
    /// Inactive obstacles are ignored (default true).
    #[serde(default = "yes")]
    pub active: bool,
}

fn yes() -> bool {
    true
}

/// One obstacle on a muscle's path (OpenSim's `PathWrap`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathWrapSpec {
    /// Name of a wrap object of some body.
    pub object: String,
    /// Path points `[first, last]` (1-based, inclusive, counting every point of `path`) the
    /// wrap applies to; default the whole path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[usize; 2]>,
}

/// Curve constants applied to every muscle unless the muscle overrides them.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MuscleDefaults {
    /// Curve family of every muscle (default `authors`).
    pub model: CurveFamily,
    /// Series-element strain at F_max (dimensionless, default 0.04).
    pub strain_at_f_max: f64,
    /// Gaussian force–length width in units of L_opt (default 0.56).
    pub force_length_width: f64,
    /// Force–velocity constant A (default 0.25).
    pub fv_shape_a: f64,
    /// Eccentric plateau g_max (default 1.5).
    pub fv_g_max: f64,
    /// Maximum shortening velocity in L_opt per second (default 10).
    pub v_max_per_l_opt: f64,
    /// Parallel element for every muscle (default: none, as in the authors' model).
    pub parallel_element: Option<ParallelElement>,
    /// Curve parameters of `thelen2003` muscles (OpenSim 4.6 `Thelen2003Muscle` defaults;
    /// OpenSim's property names such as `FmaxTendonStrain` are accepted).
    pub thelen2003: Thelen2003,
    /// Curve parameters of `degroote2016` muscles (OpenSim 4.6 `DeGrooteFregly2016Muscle`
    /// defaults).
    pub degroote2016: DeGroote2016,
    /// Curve parameters of `millard2012` muscles (OpenSim 4.6 `Millard2012EquilibriumMuscle`
    /// defaults; curve groups may be keyed by OpenSim's class names).
    pub millard2012: Millard2012Params,
    /// Curve parameters of `schutte1993` muscles (OpenSim 4.6
    /// `Schutte1993Muscle_Deprecated` defaults; written only when changed).
    #[serde(skip_serializing_if = "Schutte1993Params::is_default")]
    pub schutte1993: Schutte1993Params,
}

impl Default for MuscleDefaults {
    fn default() -> Self {
        use crate::model::muscle::authors::*;
        MuscleDefaults {
            model: CurveFamily::Authors,
            strain_at_f_max: DEFAULT_STRAIN_AT_F_MAX,
            force_length_width: DEFAULT_FORCE_LENGTH_WIDTH,
            fv_shape_a: DEFAULT_FV_SHAPE_A,
            fv_g_max: DEFAULT_FV_G_MAX,
            v_max_per_l_opt: DEFAULT_V_MAX_PER_L_OPT,
            parallel_element: None,
            thelen2003: Thelen2003::default(),
            degroote2016: DeGroote2016::default(),
            millard2012: Millard2012Params::default(),
            schutte1993: Schutte1993Params::default(),
        }
    }
}

/// A path point fixed to ground or to a named body.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathPointSpec {
    /// `ground` or a body name.
    pub body: String,
    /// Coordinates in that body's frame (world frame for ground) (m); for a moving point,
    /// informational (its location at the default posture).
    #[serde(default)]
    pub point: [f64; 3],
    /// On the path only while a coordinate is in a range (OpenSim's `ConditionalPathPoint`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditional: Option<ConditionalSpec>,
    /// Coordinates in the body frame as functions of coordinates (OpenSim's
    /// `MovingPathPoint`); replaces `point`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving: Option<MovingSpec>,
}

/// The condition of a conditional path point.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionalSpec {
    /// Coordinate name.
    pub coordinate: String,
    /// Active range `[lo, hi]` (inclusive; rad or m).
    pub range: [f64; 2],
}

/// One coordinate of a moving point: `function(coordinate)` (m).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingAxisSpec {
    /// Coordinate name (may be omitted for a constant function).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// The function.
    pub function: FunctionSpec,
}

/// The location functions of a moving path point (body frame).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingSpec {
    /// x (m).
    pub x: MovingAxisSpec,
    /// y (m).
    pub y: MovingAxisSpec,
    /// z (m).
    pub z: MovingAxisSpec,
}

/// Constant-moment-arm geometry `L = length_at_zero − Σ_j moment_arms[j] q_j`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantArmsSpec {
    /// Muscle–tendon length at q = 0 (m).
    pub length_at_zero: f64,
    /// One moment arm per joint (m).
    pub moment_arms: Vec<f64>,
}

/// One muscle. Exactly one of `path` and `constant_moment_arms` must be given.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleSpec {
    /// Unique name.
    pub name: String,
    /// Curve family (default: `muscle_defaults.model`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<CurveFamily>,
    /// Maximum isometric force (N).
    pub f_max: f64,
    /// Optimal fibre length (m).
    pub l_opt: f64,
    /// Tendon slack length (m).
    pub l_slack: f64,
    /// Maximum shortening velocity (m/s); default `v_max_per_l_opt · l_opt`.
    #[serde(default)]
    pub v_max: Option<f64>,
    /// Pennation angle at the optimal fibre length (deg, in [0, 90); default 0). Used by
    /// OpenSim's families (constant fibre thickness); informational for `authors`, whose
    /// force acts along the line.
    #[serde(default)]
    pub pennation_deg: Option<f64>,
    /// This muscle's `thelen2003` parameters, replacing `muscle_defaults.thelen2003`
    /// (fields left out take OpenSim's defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thelen2003: Option<Thelen2003>,
    /// This muscle's `degroote2016` parameters, replacing `muscle_defaults.degroote2016`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub degroote2016: Option<DeGroote2016>,
    /// This muscle's `millard2012` parameters, replacing `muscle_defaults.millard2012`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub millard2012: Option<Millard2012Params>,
    /// This muscle's `schutte1993` parameters (its curves), replacing
    /// `muscle_defaults.schutte1993`; its `V_max` is `l_opt/time_scale`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schutte1993: Option<Schutte1993Params>,
    /// Override of the series-element strain at F_max.
    #[serde(default)]
    pub strain_at_f_max: Option<f64>,
    /// Override of the parallel element (`null` keeps the default).
    #[serde(default)]
    pub parallel_element: Option<ParallelElement>,
    /// Polyline path (two or more points).
    #[serde(default)]
    pub path: Option<Vec<PathPointSpec>>,
    /// Wrapping obstacles of the path, applied in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wraps: Vec<PathWrapSpec>,
    /// How a path with two or more wraps iterates: `opensim` (default: OpenSim 4.6's
    /// iteration, its lengths and moment arms) or `converged` (the fixed point).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrapping: Option<crate::model::path::wrap::Wrapping>,
    /// Constant moment arms.
    #[serde(default)]
    pub constant_moment_arms: Option<ConstantArmsSpec>,
}

/// The reference as written in the problem file. Angles in degrees where the key says so.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// Constant target.
    Step {
        /// Target joint angles (deg).
        target_deg: Vec<f64>,
    },
    /// Quintic minimum-jerk move from `from_deg` to `to_deg`, then hold.
    MinimumJerk {
        /// Start posture (deg).
        from_deg: Vec<f64>,
        /// End posture (deg).
        to_deg: Vec<f64>,
        /// Start time of the move (s).
        #[serde(default)]
        start_s: f64,
        /// Duration of the move (s, > 0).
        duration_s: f64,
    },
    /// Tabulated trajectory from a CSV file: a header line, then rows `t, q_1, …, q_n`
    /// (t in s; angles in rad, or in deg when a column name ends in `_deg`). The path is
    /// relative to the problem file.
    Table {
        /// CSV file.
        file: PathBuf,
    },
    /// An OpenSim motion (`.mot`/`.sto`, or a CSV table with a header): columns matched by
    /// coordinate name, degrees when `inDegrees=yes`. The path is relative to the problem
    /// file.
    Motion {
        /// Motion file.
        file: PathBuf,
        /// Zero-phase Butterworth low-pass cut-off (Hz); none: the samples as they are.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lowpass_hz: Option<f64>,
        /// Butterworth order of each filter pass (default 3, OpenSim's).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lowpass_order: Option<usize>,
        /// The window's start (s, the motion's own time; OpenSim's initial time): the first
        /// frame is the last sample at or before it. Default: the file's first sample.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        t_start: Option<f64>,
        /// The window's end (s; OpenSim's final time). Default: the file's last sample.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        t_end: Option<f64>,
    },
}
