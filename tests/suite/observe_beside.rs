//! The observers beside the loop (`sinew::sim::beside`): every record reaches them, in order
//! and unchanged; their first error ends the run and is the error reported; a run whose
//! observers fail partway still stops (no endless loop, no hang).

use sinew::sim::beside::observe_beside;
use sinew::sim::{Observer, RunInfo, StepRecord};
use sinew::SinewError;

/// Keeps each record's index and time; fails at record `fail_at` if set.
#[derive(Default)]
struct Seen {
    started: bool,
    finished: bool,
    seen: Vec<(usize, f64)>,
    fail_at: Option<usize>,
}

impl Observer for Seen {
    fn start(&mut self, _info: &RunInfo) {
        self.started = true;
    }
    fn record(&mut self, rec: &StepRecord) -> sinew::Result<()> {
        if Some(rec.index) == self.fail_at {
            return Err(SinewError::Infeasible {
                context: "test observer".into(),
                reason: format!("full at {}", rec.index),
            });
        }
        self.seen.push((rec.index, rec.t));
        Ok(())
    }
    fn finish(&mut self) {
        self.finished = true;
    }
}

fn info() -> RunInfo {
    RunInfo {
        problem: "beside".into(),
        resolver: sinew::ResolverKind::Qp,
        records: 0,
        joint_names: vec!["q".into()],
        joint_motion_types: vec![sinew::model::MotionType::Rotational],
        muscle_names: vec!["m".into()],
        dt_s: 1e-3,
        load_columns: Vec::new(),
        actuator_names: Vec::new(),
        actuator_optimal_force: Vec::new(),
        actuator_columns: Vec::new(),
    }
}

/// A loop of `n` records (index k at t = k ms) through `obs`; how many it sent before an error.
fn run(obs: &mut dyn Observer, n: usize) -> sinew::Result<usize> {
    obs.start(&info());
    let mut rec = StepRecord::zeros(1, 1);
    let mut sent = 0;
    let out = (|| {
        for k in 0..n {
            rec.index = k;
            rec.t = k as f64 * 1e-3;
            rec.q[0] = k as f64;
            obs.record(&rec)?;
            sent += 1;
        }
        Ok(())
    })();
    obs.finish();
    out.map(|()| sent)
}

#[test]
fn every_record_reaches_the_observers_in_order() {
    let mut seen = Seen::default();
    let (sent, _) = observe_beside(true, || &mut seen, |front| run(front, 1000)).unwrap();
    assert_eq!(sent, 1000);
    assert!(seen.started && seen.finished);
    assert_eq!(seen.seen.len(), 1000);
    assert!(seen.seen.iter().enumerate().all(|(k, &(i, t))| i == k && t == k as f64 * 1e-3));
}

#[test]
fn the_observers_first_error_ends_the_run_and_is_reported() {
    let mut seen = Seen { fail_at: Some(100), ..Seen::default() };
    let mut sent_before_stop = 0;
    let err = observe_beside(
        true,
        || &mut seen,
        |front| {
            let r = run(front, 100_000);
            sent_before_stop = match &r {
                Ok(n) => *n,
                Err(_) => usize::MAX,
            };
            r
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("full at 100"), "{err}");
    // The loop stopped soon after (not all 100,000 records), and the observers kept the
    // records before the failing one, in order.
    assert_eq!(sent_before_stop, usize::MAX, "the loop ran to its end");
    assert_eq!(seen.seen.len(), 100);
    assert!(seen.seen.iter().enumerate().all(|(k, &(i, _))| i == k));
}
