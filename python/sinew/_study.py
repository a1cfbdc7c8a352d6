"""Studies on any executor: the jobs of a study are data (``study_jobs``), a worker runs one
(``run_job``) and the records merge into the report (``merge_records``), with the checks of
``sinew study-merge``. ``run_study(study, executor=...)`` drives the three on anything with
``submit(fn, arg)`` (``concurrent.futures`` executors, a dask ``Client`` or its
``get_executor()``, loky/joblib's ``get_reusable_executor()``) or ``apply_async(fn, args)``
(``multiprocessing.Pool``, ``ray.util.multiprocessing.Pool``).

Failures are data: a job whose future raises (a worker that died, a lost connection) comes
back as a failed record with the exception as its reason. With ``out`` each record is
written to ``out/runs/`` (atomically) as it arrives, and ``resume=True`` reuses them, so a
half-finished run continues with the missing jobs (and, with ``retry_failed=True``, the
failed ones) in one call.
"""

import concurrent.futures
import time

from . import _sinew

#: Jobs handed to the executor at once: enough to keep a cluster busy, few enough that the
#: client does not hold 10⁵ futures.
DEFAULT_WINDOW = 1024


class _Pending:
    """A future of an ``apply_async`` pool (``.get()``) seen as one with ``.result()``."""

    def __init__(self, async_result):
        self._r = async_result

    def result(self):
        return self._r.get()

    def cancel(self):
        return False


def _submitter(executor):
    """``job -> future`` for an executor with ``submit`` or a pool with ``apply_async``."""
    if hasattr(executor, "submit"):
        return lambda job: executor.submit(_sinew.run_job, job)
    if hasattr(executor, "apply_async"):
        return lambda job: _Pending(executor.apply_async(_sinew.run_job, (job,)))
    raise TypeError(
        "executor: expected an object with submit(fn, arg) (concurrent.futures, dask) or "
        f"apply_async(fn, args) (multiprocessing or ray Pool), got {type(executor).__name__}"
    )


def _finished(pending):
    """Some finished futures of ``pending`` (a dict future -> job), waiting for one."""
    futures = list(pending)
    if all(isinstance(f, concurrent.futures.Future) for f in futures):
        done, _ = concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED)
        return list(done)
    # Other futures (dask's, a pool's): the oldest first.
    return futures[:1]


def _failed(job, e):
    """The failed record of `job` whose worker raised `e`."""
    return _sinew.failed_record(job, f"{type(e).__name__}: {e}")


def _record(future, job):
    """The record a future gives, or the job's failed record with the exception."""
    try:
        return future.result()
    except Exception as e:  # a worker that died, a lost connection, ...: data, not an error
        return _failed(job, e)


def run_study(study, jobs=None, *, executor=None, out=None, resume=False, retry_failed=False, window=None):
    """Run a what-if weighting study (``sinew study``).

    Without ``executor`` the study runs in this process on ``jobs`` threads (default: all
    cores). With ``executor`` each job is submitted as data (``study_jobs``) to
    ``executor.submit(sinew.run_job, job)`` (or ``apply_async``), at most ``window`` at once
    (default 1024), and the records are merged (``merge_records``); a job whose future raises
    is a failed record with the exception as its reason.

    ``out`` (a folder): every record is written to ``out/runs/`` as it arrives and the report
    to ``out/study.json`` and ``out/study.csv``; ``resume`` reuses the records already there,
    ``retry_failed`` runs the failed ones again (so ``resume=True, retry_failed=True`` runs
    exactly the missing and failed jobs). Returns the dict of the in-process run: ``report``
    (study.json), ``table`` and ``rows`` (study.csv); the report equals ``sinew study``'s but
    for the wall-clock fields. Ctrl-C cancels the pending jobs and raises
    ``KeyboardInterrupt``; the records already written stay for a resume.
    """
    if executor is None:
        return _sinew.run_study(study, jobs=jobs, out=out, resume=resume, retry_failed=retry_failed)
    if jobs is not None:
        raise ValueError("jobs: the executor decides how many jobs run at once; pass one or the other")
    if out is None and (resume or retry_failed):
        raise ValueError("resume: reuses the records in a folder; pass out= too")
    start = time.monotonic()
    kept = []
    if out is not None and resume:
        kept = [r for r in _sinew.read_records(study, out) if r["ok"] or not retry_failed]
    records = {r["index"]: r for r in kept}
    todo = iter(_sinew.study_jobs(study, done=kept))
    submit = _submitter(executor)
    window = DEFAULT_WINDOW if window is None else int(window)
    if window < 1:
        raise ValueError(f"window: at least one job at a time, got {window}")
    pending = {}

    def keep(record):
        if out is not None:
            _sinew.write_record(study, out, record)
        records[record["index"]] = record

    try:
        while True:
            while len(pending) < window:
                job = next(todo, None)
                if job is None:
                    break
                try:
                    pending[submit(job)] = job
                except Exception as e:  # a broken pool refuses new work: the job failed
                    keep(_failed(job, e))
            if not pending:
                break
            for future in _finished(pending):
                keep(_record(future, pending.pop(future)))
    except BaseException:
        for future in pending:
            future.cancel()
        raise
    ordered = [records[i] for i in sorted(records)]
    return _sinew.merge_records(study, ordered, out=out, wall_time_s=time.monotonic() - start)
