//! Where a muscle path is not smooth along a motion: OpenSim's `ConditionalPathPoint`s join or
//! leave their path when a coordinate crosses a bound, so the path length `L(q)` jumps there
//! (gait10dof18musc's gastrocnemii: `med_gas_*-P2` at knee angle −45°, 0.56 mm). Static
//! optimisation does not mind (each frame stands alone); a closed loop does: the muscle force
//! jumps with the tendon's stretch, the torque error with it, and the Lyapunov function `V`
//! jumps at that instant (it then decays at the design rate again). The certificate holds
//! between switches, not across them; this module finds them so that the run can say so.

use crate::control::Motion;
use crate::model::{Model, PointKind};
use serde::{Deserialize, Serialize};

/// Bisection steps that place a switch between two frames (to below a microsecond on any
/// motion a lab records).
const SWITCH_BISECTIONS: usize = 40;

/// One switch of a conditional path point along a motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathSwitch {
    /// The muscle.
    pub muscle: String,
    /// The coordinate whose bound the point's condition crossed.
    pub coordinate: String,
    /// When, on the run's clock (s; 0 at the motion's first frame, as `trajectory.csv`).
    pub t_s: f64,
    /// Whether the point joined the path (`true`) or left it.
    pub joins: bool,
}

/// Every switch of a conditional path point of `model` along `motion` (the motion's spline
/// between its frames), in time order.
pub fn path_switches(model: &Model, motion: &Motion) -> Vec<PathSwitch> {
    let names = model.tree.coordinate_names();
    // Only the point's own coordinate decides whether it is on the path.
    let mut q = vec![0.0; model.dof()];
    let mut active_at = |t: f64, point: &crate::model::PathPoint, coordinate: Option<usize>| {
        if let Some(c) = coordinate {
            q[c] = motion.coordinate_at(c, t);
        }
        point.is_active(&q)
    };
    let mut out = Vec::new();
    let t0 = motion.time.first().copied().unwrap_or(0.0);
    let frames = motion.knot_frames();
    for mu in &model.muscles {
        let Some(points) = mu.geometry.points() else { continue };
        for p in points {
            let PointKind::Conditional { coordinate, .. } = &p.kind else { continue };
            let c = *coordinate;
            let mut before = frames.first().map(|&t| active_at(t, p, c));
            for w in frames.windows(2) {
                let now = active_at(w[1], p, c);
                if before != Some(now) {
                    let (mut lo, mut hi) = (w[0], w[1]);
                    for _ in 0..SWITCH_BISECTIONS {
                        let mid = 0.5 * (lo + hi);
                        if active_at(mid, p, c) == now {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    out.push(PathSwitch {
                        muscle: mu.name.clone(),
                        coordinate: coordinate.map_or_else(|| "-".to_string(), |c| names[c].clone()),
                        t_s: hi - t0,
                        joins: now,
                    });
                }
                before = Some(now);
            }
        }
    }
    out.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    out
}
