//! Model quantities at one state (the object `sinew inspect --json` prints, interfaces.md),
//! built once here for the CLI and the Python package.

use crate::problem::Problem;
use serde::{Deserialize, Serialize};

/// One muscle at the inspected state.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MuscleInspection {
    /// Name.
    pub name: String,
    /// Path length `L(q)` (m).
    pub length: f64,
    /// Path length rate `dL/dt` (m/s).
    pub length_rate: f64,
    /// Moment arms `−∂L/∂q_j` per coordinate (m, or dimensionless for prismatic joints).
    pub moment_arms: Vec<f64>,
    /// Their time derivatives at `q̇`.
    pub moment_arm_rates: Vec<f64>,
}

/// Model quantities at `(q, q̇)`: `M(q) q̈ + c(q, q̇) + g(q) = τ`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Inspection {
    /// Joint angles (rad).
    pub q: Vec<f64>,
    /// Joint velocities (rad/s).
    pub qd: Vec<f64>,
    /// Coordinate names, in the order of `q`.
    pub coordinates: Vec<String>,
    /// Mass matrix `M(q)`, row by row.
    pub mass_matrix: Vec<Vec<f64>>,
    /// `c(q, q̇) = C(q, q̇) q̇` (N·m).
    pub coriolis: Vec<f64>,
    /// `g(q)` (N·m).
    pub gravity: Vec<f64>,
    /// Sum of the body masses (kg).
    pub total_mass: f64,
    /// Kinetic energy (J).
    pub kinetic_energy: f64,
    /// Potential energy (J).
    pub potential_energy: f64,
    /// Per muscle: length, moment arms and their rates.
    pub muscles: Vec<MuscleInspection>,
    /// Body points asked for (`--point BODY:x,y,z`): position, velocity, Jacobian.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointInspection>,
}

/// One body point at the inspected state ([`crate::model::rigid::Tree::point_kinematics`]).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PointInspection {
    /// Body name.
    pub body: String,
    /// The point in the body frame (m).
    pub point: [f64; 3],
    /// World position `x_p` (m).
    pub position: [f64; 3],
    /// World velocity `ẋ_p = J_p q̇` (m/s).
    pub velocity: [f64; 3],
    /// Translational Jacobian `J_p = ∂x_p/∂q`, 3 rows of one entry per coordinate (m/rad).
    pub jacobian: Vec<Vec<f64>>,
}

impl Inspection {
    /// The quantities of `p`'s model at `(q, q̇)`. Both must have one entry per coordinate
    /// (the callers check and report that with their own argument names).
    pub fn at(p: &Problem, q: &[f64], qd: &[f64]) -> Inspection {
        let n = p.model.dof();
        assert!(q.len() == n && qd.len() == n, "inspect: q and q̇ need {n} entries");
        let d = p.model.dynamics(q, qd);
        let k = p.model.muscle_kinematics(q, qd);
        let row = |m: &crate::math::DMat, i: usize| m.row(i).iter().copied().collect::<Vec<f64>>();
        let muscles = p
            .model
            .muscles
            .iter()
            .enumerate()
            .map(|(i, mu)| MuscleInspection {
                name: mu.name.clone(),
                length: k.length[i],
                length_rate: k.length_rate[i],
                moment_arms: row(&k.moment_arms, i),
                moment_arm_rates: row(&k.moment_arm_rate, i),
            })
            .collect();
        Inspection {
            q: q.to_vec(),
            qd: qd.to_vec(),
            coordinates: p.model.tree.coordinate_names(),
            mass_matrix: (0..d.mass_matrix.nrows()).map(|i| row(&d.mass_matrix, i)).collect(),
            coriolis: d.coriolis.iter().copied().collect(),
            gravity: d.gravity.iter().copied().collect(),
            total_mass: p.model.tree.total_mass(),
            kinetic_energy: p.model.tree.kinetic_energy(q, qd),
            potential_energy: p.model.tree.potential_energy(q),
            muscles,
            points: Vec::new(),
        }
    }

    /// The point `point` (m, body frame) of the body called `body` at `(q, q̇)`; `None` if
    /// the model has no such body.
    pub fn point(p: &Problem, q: &[f64], qd: &[f64], body: &str, point: [f64; 3]) -> Option<PointInspection> {
        let tree = &p.model.tree;
        let b = tree.bodies.iter().position(|x| x.name == body)?;
        let k = tree.point_kinematics(q, qd, &tree.body_point(b, &point.into()));
        Some(PointInspection {
            body: body.to_string(),
            point,
            position: k.position.into(),
            velocity: k.velocity.into(),
            jacobian: (0..3).map(|r| k.jacobian.row(r).iter().copied().collect()).collect(),
        })
    }
}
