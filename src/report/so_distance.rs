//! The distance of a run's forces from static optimisation (`so_distance`), as an observer of
//! the loop: it shows the drift of the rate-level resolvers and the convergence of `effort`.

use crate::math::DVec;
use crate::model::actuators::ActuatorMap;
use crate::model::{Actuators, Model, MuscleLimits, Workspace};
use crate::qp::QpBackend;
use crate::sim::{Observer, RunInfo, StepRecord};
use crate::static_opt::{ActuatorColumns, StaticOpt, StaticOptCost, StaticOptProblem, StaticOptStatus};

/// The distance of the forces from static optimisation at each record (unweighted, at the
/// current posture, muscle torque and contractile lengths; warm-started), for the
/// `so_distance` column: it shows the drift of the rate-level resolvers and the convergence
/// of `effort` over time.
///
/// An observer in front of another: it computes the distance only at the records the other
/// asks for ([`Observer::wants_so_distance`]: every record kept in memory by
/// [`crate::sim::TraceRecorder`], the records a [`crate::sim::Decimated`] trace keeps for the
/// figures) and passes every record on; the others carry NaN. Each distance is one static
/// optimisation at the record's state, warm-started from the last.
///
/// With actuators ([`SoDistance::with_actuators`]) the optimisation is over the muscles and the
/// actuators for the whole torque `RᵀΦ + D f`, and the distance includes the actuations,
/// `‖((Φ − Φ_SO)/F_max, (f − f_SO)/F_opt)‖₂`.
pub struct SoDistance<'a, O> {
    model: &'a Model,
    limits: &'a [MuscleLimits],
    cost: StaticOptCost,
    /// The observer the records go on to.
    pub inner: O,
    /// The record with its distance (reused).
    rec: StepRecord,
    solver: StaticOpt,
    ones: DVec,
    phi_so: DVec,
    /// Model pass, forces, torque and contractile lengths at a record's state (records that
    /// come from the dense output have no evaluation of their own).
    ws: Workspace,
    phi: DVec,
    tau: DVec,
    l_ce: DVec,
    actuators: &'a Actuators,
    map: ActuatorMap,
}

/// No actuators.
static NO_ACTUATORS: Actuators = Actuators { items: Vec::new() };

impl<'a, O: Observer> SoDistance<'a, O> {
    /// The distance of `model`'s forces (muscle limits `limits`, cost `cost`) at the records
    /// `inner` asks for ([`Observer::wants_so_distance`]), then the records on to `inner`.
    pub fn new(model: &'a Model, limits: &'a [MuscleLimits], cost: StaticOptCost, inner: O) -> Self {
        let (n, m) = (model.dof(), model.n_muscles());
        SoDistance {
            model,
            limits,
            cost,
            inner,
            rec: StepRecord::zeros(n, m),
            solver: StaticOpt::new(QpBackend::ActiveSet),
            ones: DVec::from_element(m, 1.0),
            phi_so: DVec::zeros(m),
            ws: Workspace::new(model),
            phi: DVec::zeros(m),
            tau: DVec::zeros(n),
            l_ce: DVec::zeros(m),
            actuators: &NO_ACTUATORS,
            map: ActuatorMap::new(n, 0),
        }
    }

    /// The same with the actuators `actuators` (their actuations are the records'
    /// `actuator_force`).
    pub fn with_actuators(mut self, actuators: &'a Actuators) -> Self {
        self.map = ActuatorMap::new(self.model.dof(), actuators.len());
        self.actuators = actuators;
        self
    }

    /// The distance at the state `(q, q̇, S)` of record `rec` (a pass of the muscle geometry of
    /// its own: the distance needs `L` and `R` only).
    fn of_record(&mut self, rec: &StepRecord) -> f64 {
        let model = self.model;
        // The geometry as the loop computed it: on dual numbers for a record of an evaluation
        // (its moment arms equal the evaluation's bit for bit), on real numbers for one from
        // the dense output.
        if rec.evaluated {
            model.muscle_geometry_dual_into(rec.q.as_slice(), rec.qd.as_slice(), &mut self.ws);
        } else {
            model.muscle_geometry_into(rec.q.as_slice(), rec.qd.as_slice(), &mut self.ws);
        }
        let kin = &self.ws.kin;
        for (i, mu) in model.muscles.iter().enumerate() {
            self.phi[i] = mu.hill.force(rec.s[i]);
            self.l_ce[i] = kin.length[i] - rec.s[i];
        }
        self.tau.gemv_tr(1.0, &kin.moment_arms, &self.phi, 0.0);
        let actuated = !self.actuators.is_empty();
        if actuated {
            self.map.update(self.actuators, &model.tree, self.ws.frames());
            self.tau.gemv(1.0, &self.map.d, &rec.actuator_force, 1.0);
        }
        let p = StaticOptProblem {
            model,
            lengths: &kin.length,
            moment_arms: &kin.moment_arms,
            torque: self.tau.as_slice(),
            contractile: Some(&self.l_ce),
            weights: &self.ones,
            limits: self.limits,
            cost: self.cost,
            actuators: actuated.then_some(ActuatorColumns { actuators: self.actuators, map: &self.map.d }),
        };
        if self.solver.solve(&p, &mut self.phi_so) != StaticOptStatus::Solved {
            return f64::NAN;
        }
        let mut d2 = 0.0;
        for (i, mu) in model.muscles.iter().enumerate() {
            let d = (self.phi[i] - self.phi_so[i]) / mu.hill.f_max;
            d2 += d * d;
        }
        for (j, a) in self.actuators.items.iter().enumerate() {
            let d = (rec.actuator_force[j] - self.solver.actuator_force()[j]) / a.optimal_force;
            d2 += d * d;
        }
        d2.sqrt()
    }
}

impl<O: Observer> Observer for SoDistance<'_, O> {
    fn start(&mut self, info: &RunInfo) {
        self.inner.start(info);
    }

    fn record(&mut self, rec: &StepRecord) -> crate::Result<()> {
        if !self.inner.wants_so_distance(rec.index) {
            return self.inner.record(rec);
        }
        let d = self.of_record(rec);
        self.rec.clone_from(rec);
        self.rec.so_distance = d;
        if d.is_finite() && self.cost == StaticOptCost::Activation {
            self.rec.so_activation.clone_from(self.solver.activation());
        }
        self.inner.record(&self.rec)
    }

    fn finish(&mut self) {
        self.inner.finish();
    }

    fn wants_records(&self) -> bool {
        self.inner.wants_records()
    }
}
