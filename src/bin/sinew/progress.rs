//! Progress bars on stderr: over the records of one run ([`StepBar`], an observer of the
//! loop) and over whole jobs ([`JobsBar`], [`StudyBar`]). They draw only when stderr is a
//! terminal, and never with `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sinew::sim::{Observer, RunInfo, StepRecord};

/// Template of the progress bars: label, bar, percentage, elapsed and remaining time.
const BAR_TEMPLATE: &str = "{msg} [{bar:30}] {percent:>3}%  {elapsed} elapsed, ~{eta} left";

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template(BAR_TEMPLATE).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("#>-")
}

/// A progress bar over the records of one run, as an [`Observer`] of the loop. It draws on
/// stderr only when stderr is a terminal (indicatif's `ProgressDrawTarget::stderr()` hides
/// itself otherwise), and never with `--quiet`.
pub struct StepBar {
    enabled: bool,
    bar: Option<ProgressBar>,
}

impl StepBar {
    pub fn new(enabled: bool) -> Self {
        StepBar { enabled, bar: None }
    }
}

impl Observer for StepBar {
    fn start(&mut self, info: &RunInfo) {
        if self.enabled {
            let bar = ProgressBar::with_draw_target(Some(info.records as u64), ProgressDrawTarget::stderr());
            bar.set_style(bar_style());
            bar.set_message(format!("{} [{}]", info.problem, info.resolver));
            self.bar = Some(bar);
        }
    }

    fn record(&mut self, _rec: &StepRecord) -> sinew::Result<()> {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
        Ok(())
    }

    fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// A progress bar over whole jobs (the resolvers of `compare`), with the same rules as
/// [`StepBar`].
pub struct JobsBar {
    bar: Option<ProgressBar>,
    label: String,
}

impl JobsBar {
    pub fn new(enabled: bool, label: &str, jobs: usize) -> Self {
        let bar = enabled.then(|| {
            let bar = ProgressBar::with_draw_target(Some(jobs as u64), ProgressDrawTarget::stderr());
            bar.set_style(bar_style());
            bar.set_message(label.to_string());
            bar
        });
        JobsBar { bar, label: label.to_string() }
    }

    pub fn working_on(&self, what: &str) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!("{}: {what}", self.label));
        }
    }

    pub fn done_one(&self) {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Study progress: one tick per finished job, as a [`sinew::run::study::StudyObserver`] (the
/// bar is `Sync`, the jobs run on a thread pool).
pub struct StudyBar(pub JobsBar);

impl sinew::run::study::StudyObserver for StudyBar {
    fn job_finished(&self, _done: usize, _total: usize, record: &sinew::run::study::RunRecord) {
        self.0.working_on(&format!("{} seed {}", record.variant, record.seed));
        self.0.done_one();
    }
}
