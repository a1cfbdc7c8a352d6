//! The path's pass over its wrapping obstacles (OpenSim's `GeometryPath::applyWrapObjects`):
//! for every obstacle of the path, in order, the segment it wraps over gets two tangent
//! points and the arc between them; with several obstacles the pass repeats until the
//! length settles (the semantics in [`super::wrap`]).

use super::wrap::{
    re3, Contact, PathWrap, WrapAction, Wrapping, ITERATION_TOLERANCE_M, MAX_PASSES, OPENSIM_MAX_PASSES,
    OPENSIM_TOLERANCE_M,
};
use super::{PathNode, PathPoint};
use crate::math::{Scalar, Vec3};
use crate::model::rigid::Frames;

/// Reused buffers of the wrapping iteration.
#[derive(Clone, Debug)]
pub struct WrapScratch<T: Scalar> {
    /// Order in which the obstacles are applied.
    order: Vec<usize>,
    /// The last action of each obstacle in a pass.
    actions: Vec<WrapAction>,
    /// [`Wrapping::Opensim`]: each obstacle's two tangent points as OpenSim first
    /// measured them (world, m).
    seen: Vec<[Option<Vec3<T>>; 2]>,
}

impl<T: Scalar> Default for WrapScratch<T> {
    fn default() -> Self {
        WrapScratch { order: Vec::new(), actions: Vec::new(), seen: Vec::new() }
    }
}

/// Insert the tangent points and arcs of every obstacle the path wraps over into `nodes`
/// (OpenSim's iteration, see the module docs); with [`Wrapping::Opensim`] the tangent
/// points carry OpenSim's cached positions ([`PathNode::seen`]). `nodes` holds the active
/// path points in order; allocates only while `nodes` and `scratch` grow.
pub(crate) fn apply_wraps<T: Scalar>(
    wraps: &[PathWrap],
    points: &[PathPoint],
    wrapping: Wrapping,
    q: &[T],
    f: &Frames<T>,
    nodes: &mut Vec<PathNode<T>>,
    scratch: &mut WrapScratch<T>,
) {
    let n = wraps.len();
    if n == 0 {
        return;
    }
    scratch.order.clear();
    scratch.order.extend(0..n);
    scratch.actions.clear();
    scratch.actions.resize(n, WrapAction::NoWrap);
    // With one obstacle the single pass measures its own tangent points: both kinds agree.
    let cached = wrapping == Wrapping::Opensim && n >= 2;
    scratch.seen.clear();
    scratch.seen.resize(n, [None, None]);
    let (passes, tolerance) = match (n, wrapping) {
        (1, _) => (1, 0.0),
        (_, Wrapping::Opensim) => (OPENSIM_MAX_PASSES, OPENSIM_TOLERANCE_M),
        (_, Wrapping::Exact) => (MAX_PASSES, ITERATION_TOLERANCE_M),
    };
    let mut last_length = f64::INFINITY;
    for pass in 0..passes {
        for i in 0..n {
            let w_index = scratch.order[i];
            let w = &wraps[w_index];
            scratch.actions[i] = WrapAction::NoWrap;
            remove_wrap(nodes, w_index);
            if !w.active {
                continue;
            }
            let (first, last) = w.range.unwrap_or((0, points.len() - 1));
            let last = last.min(points.len() - 1);
            let Some(kf) = (first..=last).find(|&k| points[k].is_active(q)) else { return };
            let Some(kl) = (first..=last).rev().find(|&k| points[k].is_active(q)) else { return };
            let (Some(start), Some(end)) =
                (nodes.iter().position(|nd| nd.point == Some(kf)), nodes.iter().position(|nd| nd.point == Some(kl)))
            else {
                return;
            };
            let (rot, origin) = w.placement(f);
            let rt = rot.transpose();
            let to_local = |x: &Vec3<T>| rt * (x - origin);
            let mut best: Option<(usize, Contact<T>)> = None;
            let mut min_change = f64::INFINITY;
            for pt1 in start..end {
                let (n1, n2) = (nodes[pt1], nodes[pt1 + 1]);
                if n1.wrap.is_some() && n1.wrap == n2.wrap {
                    continue;
                }
                let (x1, x2) = (to_local(&n1.pos), to_local(&n2.pos));
                let (action, contact) = w.wrap_line(&x1, &x2, wrapping, n == 1);
                scratch.actions[i] = action;
                match (action, contact) {
                    (WrapAction::Mandatory, Some(c)) => {
                        best = Some((pt1, c));
                        break;
                    }
                    (WrapAction::Wrapped, Some(c)) => {
                        // OpenSim compares lengths measured from the ends' cached positions.
                        let (m1, m2) = if cached {
                            (to_local(&measure(&mut scratch.seen, &n1)), to_local(&measure(&mut scratch.seen, &n2)))
                        } else {
                            (x1, x2)
                        };
                        let change =
                            (re3(&(c.r1 - m1)).norm() + c.arc.re() + re3(&(m2 - c.r2)).norm()) - re3(&(m2 - m1)).norm();
                        if change < min_change {
                            min_change = change;
                            best = Some((pt1, c));
                        }
                    }
                    _ => {}
                }
            }
            if let Some((pt1, c)) = best {
                let frame = w.frame;
                let at = |r: &Vec3<T>| origin + rot * r;
                nodes.insert(
                    pt1 + 1,
                    PathNode { pos: at(&c.r1), frame, point: None, arc: Some(c.arc), wrap: Some(w_index), seen: None },
                );
                nodes.insert(
                    pt1 + 2,
                    PathNode { pos: at(&c.r2), frame, point: None, arc: None, wrap: Some(w_index), seen: None },
                );
            }
        }
        if cached {
            // OpenSim measures the pass's length from the cached positions, caching the new ones.
            for k in 0..nodes.len() {
                let m = measure(&mut scratch.seen, &nodes[k]);
                if nodes[k].wrap.is_some() {
                    nodes[k].seen = Some(m);
                }
            }
        }
        let length = path_length(nodes);
        if (length - last_length).abs() < tolerance {
            break;
        }
        last_length = length;
        if pass == 0
            && n > 1
            && scratch.actions[0] == WrapAction::NoWrap
            && scratch.actions[1] == WrapAction::InsideRadius
        {
            scratch.order.swap(0, 1);
            remove_wrap(nodes, 0);
        }
    }
}

/// The position OpenSim measures a node at ([`Wrapping::Opensim`]): a path point's
/// own, a tangent point's as first measured (caching it now if it was not yet).
fn measure<T: Scalar>(seen: &mut [[Option<Vec3<T>>; 2]], node: &PathNode<T>) -> Vec3<T> {
    match node.wrap {
        None => node.pos,
        Some(w) => *seen[w][usize::from(node.arc.is_none())].get_or_insert(node.pos),
    }
}

/// Remove the two tangent points of obstacle `w` from the path.
fn remove_wrap<T: Scalar>(nodes: &mut Vec<PathNode<T>>, w: usize) {
    if let Some(j) = nodes.iter().position(|nd| nd.wrap == Some(w)) {
        nodes.remove(j);
        nodes.remove(j);
    }
}

/// Length of the path (m): straight segments (between the measured positions) and arcs.
fn path_length<T: Scalar>(nodes: &[PathNode<T>]) -> f64 {
    let mut l = 0.0;
    for k in 0..nodes.len().saturating_sub(1) {
        l += match nodes[k].arc {
            Some(a) => a.re(),
            None => re3(&(nodes[k + 1].measured() - nodes[k].measured())).norm(),
        };
    }
    l
}
