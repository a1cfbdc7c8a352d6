//! The joints as a model names them, for joint reactions.
//!
//! The tree ([`super::rigid`]) splits an OpenSim joint into elementary axes; a joint-reaction
//! analysis needs the joint back as OpenSim defines it: a parent body P carrying the joint's
//! frame F and a child body B carrying its frame M (OpenSim's `Joint`, Simbody's mobilizer
//! frames). Each frame here is a [`Placement`] in one of the tree's joint frames (or in
//! ground), so its world pose at any configuration follows from [`Frames`].

use super::rigid::{lift, lift_m, Frames, Tree};
use crate::math::{Mat3, Scalar, Vec3};
use nalgebra::{Matrix3, Vector3};

/// A frame fixed in a tree joint frame (or in ground).
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// The carrying joint frame (`None`: ground, the world frame).
    pub frame: Option<usize>,
    /// Origin in the carrying frame (m).
    pub origin: Vector3<f64>,
    /// Orientation in the carrying frame (carrying frame ← this frame).
    pub rotation: Matrix3<f64>,
}

impl Placement {
    /// The world frame.
    pub fn ground() -> Self {
        Placement { frame: None, origin: Vector3::zeros(), rotation: Matrix3::identity() }
    }

    /// World rotation (world ← this frame) and origin (m) at the frames `f`.
    pub fn world<T: Scalar>(&self, f: &Frames<T>) -> (Mat3<T>, Vec3<T>) {
        match self.frame {
            None => (lift_m(&self.rotation), lift(&self.origin)),
            Some(j) => (f.rot[j] * lift_m::<T>(&self.rotation), f.origin[j] + f.rot[j] * lift::<T>(&self.origin)),
        }
    }
}

/// One joint between a parent and a child body (names for OpenSim's column labels).
#[derive(Clone, Debug, PartialEq)]
pub struct JointFrames {
    /// The joint's name.
    pub name: String,
    /// The parent body's name (`ground` for the world).
    pub parent_name: String,
    /// The child body's name.
    pub child_name: String,
    /// The tree joint frame carrying the child body: everything the joint holds up is this
    /// frame and the frames below it.
    pub subtree: usize,
    /// The joint's frame F in the parent body.
    pub parent_frame: Placement,
    /// The parent body's own frame (ground's for the world).
    pub parent_body: Placement,
    /// The joint's frame M in the child body.
    pub child_frame: Placement,
    /// The child body's own frame.
    pub child_body: Placement,
}

impl JointFrames {
    /// One joint per tree joint, for a model without named joints: joint `j` holds its own
    /// frame (and the body on it, if exactly one), its frame M is the joint frame itself and
    /// F its placement in the parent frame (M and F coincide when the joint's value is zero).
    pub(crate) fn of_tree(tree: &Tree) -> Vec<JointFrames> {
        let body_on = |j: usize| {
            let mut on = tree.bodies.iter().filter(|b| b.joint == j);
            match (on.next(), on.next()) {
                (Some(b), None) => Some(b),
                _ => None,
            }
        };
        let own = |j: usize| match body_on(j) {
            Some(b) => (
                b.name.clone(),
                Placement { frame: Some(j), origin: b.origin, rotation: b.rotation.unwrap_or_else(Matrix3::identity) },
            ),
            None => (tree.joints[j].name.clone(), Placement { frame: Some(j), ..Placement::ground() }),
        };
        tree.joints
            .iter()
            .enumerate()
            .map(|(j, joint)| {
                let (child_name, child_body) = own(j);
                let (parent_name, parent_body) = match joint.parent {
                    None => (super::GROUND.to_string(), Placement::ground()),
                    Some(p) => own(p),
                };
                JointFrames {
                    name: joint.name.clone(),
                    parent_name,
                    child_name,
                    subtree: j,
                    parent_frame: Placement {
                        frame: joint.parent,
                        origin: joint.origin,
                        rotation: joint.rotation.unwrap_or_else(Matrix3::identity),
                    },
                    parent_body,
                    child_frame: Placement { frame: Some(j), ..Placement::ground() },
                    child_body,
                }
            })
            .collect()
    }
}
