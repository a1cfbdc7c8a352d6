//! Observers on a thread of their own, beside the loop: the loop hands each record over (a
//! copy into a reused batch) and integrates on while the observers (static optimisation at
//! the record for `so_distance`, metabolics, the files being streamed) do their work.
//!
//! Records reach the observers in order, every one of them, and the observers' first error
//! ends the run as it would have on the loop's thread (the loop stops at its next record). On
//! a machine with one core the observers run on the loop's thread, as before.

use super::observer::{Observer, RunInfo};
use super::trace::StepRecord;
use crate::error::{Result, SinewError};
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender, SyncSender};
use std::time::{Duration, Instant};

/// Records per hand-over: small enough that the observers keep pace, large enough that the
/// channel's cost per record is negligible.
const BATCH_RECORDS: usize = 32;

/// Batches in flight before the loop waits for the observers (bounds the memory held).
const BATCHES_IN_FLIGHT: usize = 8;

/// What goes from the loop to the observers' thread.
enum Message {
    Start(Box<RunInfo>),
    /// A batch and how many of its records are filled.
    Records(Vec<StepRecord>, usize),
    Finish,
}

/// The loop's side: an observer that copies each record into a batch and sends full batches.
struct Front {
    to_observers: Option<SyncSender<Message>>,
    /// Batches the observers are done with, to be filled again.
    returned: Receiver<Vec<StepRecord>>,
    batch: Vec<StepRecord>,
    filled: usize,
    wants_records: bool,
}

/// The error of a front whose observers stopped (their own error is the one reported).
fn stopped() -> SinewError {
    SinewError::Infeasible { context: "observers".into(), reason: "the observers stopped".into() }
}

impl Front {
    fn send(&mut self, m: Message) -> Result<()> {
        match &self.to_observers {
            Some(tx) if tx.send(m).is_ok() => Ok(()),
            _ => {
                self.to_observers = None;
                Err(stopped())
            }
        }
    }

    fn flush(&mut self) -> Result<()> {
        if self.filled == 0 {
            return Ok(());
        }
        let next = self.returned.try_recv().unwrap_or_default();
        let full = std::mem::replace(&mut self.batch, next);
        let n = std::mem::take(&mut self.filled);
        self.send(Message::Records(full, n))
    }
}

impl Observer for Front {
    fn start(&mut self, info: &RunInfo) {
        let _ = self.send(Message::Start(Box::new(info.clone())));
    }

    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if self.filled < self.batch.len() {
            self.batch[self.filled].clone_from(rec);
        } else {
            self.batch.push(rec.clone());
        }
        self.filled += 1;
        if self.filled == BATCH_RECORDS {
            self.flush()?;
        }
        Ok(())
    }

    fn finish(&mut self) {
        if self.flush().is_ok() {
            let _ = self.send(Message::Finish);
        }
    }

    fn wants_records(&self) -> bool {
        self.wants_records
    }
}

/// The observers' side: every message in order; the first error ends it.
fn serve<O: Observer>(obs: &mut O, inbox: Receiver<Message>, returned: Sender<Vec<StepRecord>>) -> Result<()> {
    for m in inbox {
        match m {
            Message::Start(info) => obs.start(&info),
            Message::Records(batch, n) => {
                for rec in &batch[..n] {
                    obs.record(rec)?;
                }
                let _ = returned.send(batch);
            }
            Message::Finish => obs.finish(),
        }
    }
    Ok(())
}

/// Run `body` (the loop) with an observer that hands its records to the observer `make`
/// builds on a thread of its own (`make` runs there; `wants_records` is the built observer's,
/// given up front). Returns the body's result, or the observers' error if they stopped with
/// one, and the time the loop waited for the observers to finish after the body returned.
pub fn observe_beside<O, R>(
    wants_records: bool,
    make: impl FnOnce() -> O + Send,
    body: impl FnOnce(&mut dyn Observer) -> Result<R>,
) -> Result<(R, Duration)>
where
    O: Observer,
{
    if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
        let mut obs = make();
        return body(&mut obs).map(|r| (r, Duration::ZERO));
    }
    let (to_observers, inbox) = sync_channel(BATCHES_IN_FLIGHT);
    let (give_back, returned) = channel();
    std::thread::scope(|scope| {
        let observers = scope.spawn(move || {
            let mut obs = make();
            serve(&mut obs, inbox, give_back)
        });
        let mut front =
            Front { to_observers: Some(to_observers), returned, batch: Vec::new(), filled: 0, wants_records };
        let out = body(&mut front);
        // Closing the channel lets the observers end once they have every record.
        drop(front);
        let clock = Instant::now();
        let served = observers.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
        let waited = clock.elapsed();
        // The observers' own error explains a loop that stopped because they did.
        served?;
        out.map(|r| (r, waited))
    })
}
