//! Wrapping obstacles of muscle paths (OpenSim's `WrapCylinder`, `WrapSphere`,
//! `WrapEllipsoid`): their data, validated and placed in joint frames.
//!
//! **Status:** the obstacles are read, validated and carried by the model, but
//! [`apply_wraps`] does not yet insert tangent points: paths are evaluated straight between
//! their points. The path kernel ([`super::geometry`]) already takes tangent points and arcs
//! (nodes with an arc length to the next node, no Jacobian weight on the arc side), so a
//! wrap only has to fill them in.

use super::geometry::{PathNode, PathPoint};
use super::rigid::Frames;
use crate::math::Scalar;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The side of an obstacle a path may wrap on (OpenSim's `quadrant`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Quadrant {
    /// Either side.
    #[default]
    #[serde(rename = "all")]
    All,
    /// `+x` side.
    #[serde(rename = "+x")]
    PosX,
    /// `−x` side.
    #[serde(rename = "-x")]
    NegX,
    /// `+y` side.
    #[serde(rename = "+y")]
    PosY,
    /// `−y` side.
    #[serde(rename = "-y")]
    NegY,
    /// `+z` side.
    #[serde(rename = "+z")]
    PosZ,
    /// `−z` side.
    #[serde(rename = "-z")]
    NegZ,
}

impl Quadrant {
    /// Parse OpenSim's spelling (`all`, `x`, `+x`, `-x`, …; `x` means `+x`).
    pub fn parse(s: &str) -> Option<Quadrant> {
        Some(match s.trim() {
            "all" => Quadrant::All,
            "x" | "+x" => Quadrant::PosX,
            "-x" => Quadrant::NegX,
            "y" | "+y" => Quadrant::PosY,
            "-y" => Quadrant::NegY,
            "z" | "+z" => Quadrant::PosZ,
            "-z" => Quadrant::NegZ,
            _ => return None,
        })
    }

    /// `(axis index, sign)` of a one-sided quadrant; `None` for `all`.
    pub fn side(self) -> Option<(usize, f64)> {
        match self {
            Quadrant::All => None,
            Quadrant::PosX => Some((0, 1.0)),
            Quadrant::NegX => Some((0, -1.0)),
            Quadrant::PosY => Some((1, 1.0)),
            Quadrant::NegY => Some((1, -1.0)),
            Quadrant::PosZ => Some((2, 1.0)),
            Quadrant::NegZ => Some((2, -1.0)),
        }
    }
}

/// The obstacle's shape, in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub enum WrapShape {
    /// Cylinder along its z axis (radius, length in m).
    Cylinder {
        /// m.
        radius: f64,
        /// m (centred on the origin).
        length: f64,
    },
    /// Sphere about the origin.
    Sphere {
        /// m.
        radius: f64,
    },
    /// Ellipsoid with semi-axes along x, y, z.
    Ellipsoid {
        /// m.
        radii: Vector3<f64>,
    },
}

/// One obstacle on a path, placed in a joint frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PathWrap {
    /// The wrap object's name.
    pub name: String,
    /// Shape.
    pub shape: WrapShape,
    /// Carrying joint frame (`None` = ground).
    pub frame: Option<usize>,
    /// Orientation of the obstacle frame in the joint frame.
    pub rotation: Matrix3<f64>,
    /// Obstacle origin in the joint frame (m).
    pub translation: Vector3<f64>,
    /// Allowed side.
    pub quadrant: Quadrant,
    /// Inactive obstacles are ignored.
    pub active: bool,
    /// Path-point index range `[first, last]` (0-based, inclusive) the wrap applies to;
    /// `None` = the whole path.
    pub range: Option<(usize, usize)>,
}

/// Reused buffers of the wrapping iteration.
#[derive(Clone, Debug)]
pub struct WrapScratch<T: Scalar> {
    /// Straight-path nodes before wrapping.
    pub base: Vec<PathNode<T>>,
}

impl<T: Scalar> Default for WrapScratch<T> {
    fn default() -> Self {
        WrapScratch { base: Vec::new() }
    }
}

/// Insert the tangent points and arcs of every obstacle the path wraps over into `nodes`.
/// Not implemented yet: leaves the straight path unchanged (see the module docs).
pub fn apply_wraps<T: Scalar>(
    _wraps: &[PathWrap],
    _points: &[PathPoint],
    _q: &[T],
    _f: &Frames<T>,
    _nodes: &mut Vec<PathNode<T>>,
    _scratch: &mut WrapScratch<T>,
) {
}
