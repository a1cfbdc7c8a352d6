//! Reference trajectories `q_d(t)` with three derivatives (the backstepping law needs the
//! jerk `q⃛_d` inside `Ψ̇`).
//!
//! * `step`: constant target (the paper's experiment); all derivatives zero.
//! * `minimum_jerk`: quintic `q_d = q₀ + (q₁ − q₀)(10s³ − 15s⁴ + 6s⁵)`, `s = (t − t₀)/T`,
//!   clamped to the end points outside `[t₀, t₀ + T]` (then holds).
//! * `table`: samples `(t, q…)` from a CSV file, interpolated by a natural cubic spline per
//!   joint (C² in position; the jerk is piecewise constant); held constant outside the table.
//! * `motion`: an OpenSim motion (`.mot`/`.sto`, or CSV with a header) matched by coordinate
//!   name, optionally low-passed, interpolated by a quintic spline ([`super::Motion`]);
//!   the simulation's `t = 0` is the motion's first frame.
//!
//! The file forms and the reading of tables are the boundary's
//! ([`crate::io::problem::ReferenceSpec`]).

use super::Motion;
use crate::math::CubicSpline as Spline;

/// `q_d` and its first three time derivatives at one instant (rad, rad/s, rad/s², rad/s³).
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceSample {
    /// Position (rad).
    pub q: Vec<f64>,
    /// Velocity (rad/s).
    pub qd: Vec<f64>,
    /// Acceleration (rad/s²).
    pub qdd: Vec<f64>,
    /// Jerk (rad/s³).
    pub qddd: Vec<f64>,
}

/// An evaluable reference trajectory.
#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    /// Constant target (rad).
    Step(Vec<f64>),
    /// Quintic minimum-jerk move (rad, s).
    MinimumJerk {
        /// Start posture (rad).
        from: Vec<f64>,
        /// End posture (rad).
        to: Vec<f64>,
        /// Start time (s).
        start: f64,
        /// Duration (s).
        duration: f64,
    },
    /// Spline through tabulated samples, one spline per joint.
    Table(Vec<SplineJoint>),
    /// A measured motion ([`super::Motion`]).
    Motion(Box<Motion>),
}

/// One joint's tabulated spline (opaque).
#[derive(Clone, Debug, PartialEq)]
pub struct SplineJoint(Spline);

impl SplineJoint {
    /// The spline of one joint through its samples (rad).
    pub fn new(spline: Spline) -> Self {
        SplineJoint(spline)
    }
}

impl Reference {
    /// The posture the reference ends at (rad): the "target" for settling criteria and for
    /// random initial postures.
    pub fn target(&self) -> Vec<f64> {
        match self {
            Reference::Step(q) => q.clone(),
            Reference::MinimumJerk { to, .. } => to.clone(),
            Reference::Table(s) => s.iter().map(|sp| sp.0.last_value()).collect(),
            Reference::Motion(m) => m.last(),
        }
    }

    /// The motion behind a `motion` reference.
    pub fn motion(&self) -> Option<&Motion> {
        match self {
            Reference::Motion(m) => Some(m),
            _ => None,
        }
    }

    /// `q_d(t)` and three derivatives.
    pub fn sample(&self, t: f64) -> ReferenceSample {
        let n = self.target().len();
        let mut out = ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
        self.sample_into(t, &mut out);
        out
    }

    /// [`Reference::sample`] into a reused sample (sized for this reference).
    pub fn sample_into(&self, t: f64, out: &mut ReferenceSample) {
        match self {
            Reference::Step(q) => {
                out.q.copy_from_slice(q);
                out.qd.fill(0.0);
                out.qdd.fill(0.0);
                out.qddd.fill(0.0);
            }
            Reference::MinimumJerk { from, to, start, duration } => {
                let s = ((t - start) / duration).clamp(0.0, 1.0);
                let inside = t > *start && t < start + duration;
                let (p, v, a, j) = if inside {
                    let (s2, s3) = (s * s, s * s * s);
                    (
                        10.0 * s3 - 15.0 * s3 * s + 6.0 * s3 * s2,
                        (30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2) / duration,
                        (60.0 * s - 180.0 * s2 + 120.0 * s3) / (duration * duration),
                        (60.0 - 360.0 * s + 360.0 * s2) / (duration * duration * duration),
                    )
                } else {
                    (s, 0.0, 0.0, 0.0)
                };
                for i in 0..from.len() {
                    let d = to[i] - from[i];
                    out.q[i] = from[i] + d * p;
                    out.qd[i] = d * v;
                    out.qdd[i] = d * a;
                    out.qddd[i] = d * j;
                }
            }
            Reference::Motion(m) => m.sample_into(t, out),
            Reference::Table(s) => {
                for (i, sp) in s.iter().enumerate() {
                    let [q, qd, qdd, qddd] = sp.0.eval(t);
                    out.q[i] = q;
                    out.qd[i] = qd;
                    out.qdd[i] = qdd;
                    out.qddd[i] = qddd;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(r: &Reference, t: f64) {
        let h = 1e-5;
        let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
        for j in 0..b.q.len() {
            let d1 = (c.q[j] - a.q[j]) / (2.0 * h);
            let d2 = (c.qd[j] - a.qd[j]) / (2.0 * h);
            let d3 = (c.qdd[j] - a.qdd[j]) / (2.0 * h);
            assert!((d1 - b.qd[j]).abs() < 1e-6, "velocity {d1} vs {}", b.qd[j]);
            assert!((d2 - b.qdd[j]).abs() < 1e-5, "acceleration {d2} vs {}", b.qdd[j]);
            assert!((d3 - b.qddd[j]).abs() < 1e-4, "jerk {d3} vs {}", b.qddd[j]);
        }
    }

    #[test]
    fn minimum_jerk_derivatives_match_finite_differences_and_end_points() {
        let r = Reference::MinimumJerk { from: vec![0.1, 0.2], to: vec![0.5, -0.3], start: 0.2, duration: 1.0 };
        for t in [0.3, 0.5, 0.77, 1.1] {
            fd_check(&r, t);
        }
        assert_eq!(r.sample(0.0).q, vec![0.1, 0.2]);
        let end = r.sample(5.0);
        assert!((end.q[0] - 0.5).abs() < 1e-15 && (end.q[1] + 0.3).abs() < 1e-15);
    }

    #[test]
    fn spline_interpolates_knots_and_has_consistent_derivatives() {
        let t: Vec<f64> = (0..11).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|x| (2.0 * x).sin()).collect();
        let s = Spline::new(t.clone(), y.clone());
        for (tk, yk) in t.iter().zip(&y) {
            assert!((s.eval(*tk)[0] - yk).abs() < 1e-12);
        }
        let r = Reference::Table(vec![SplineJoint(s)]);
        for x in [0.15, 0.42, 0.83] {
            fd_check(&r, x);
        }
        // Close to the function it samples.
        assert!((r.sample(0.45).q[0] - 0.9f64.sin()).abs() < 1e-3);
    }
}
