"""Studies beyond one process: jobs as data, records byte-identical to the CLI's, merges with
the checks of `sinew study-merge`, failures as data (a killed worker), a resume in one call,
any executor (a process pool, a multiprocessing pool, dask.distributed on a LocalCluster),
and Ctrl-C: always KeyboardInterrupt, promptly, for every long call."""

import concurrent.futures
import json
import multiprocessing
import os

import pytest

import sinew
from conftest import ARM26, ROOT, SHOULDER, load_json, press_ctrl_c_until_stopped

ROTATOR_CUFF = ROOT / "problems" / "studies" / "rotator_cuff.json"


def without_wall(value):
    """A report or record without its wall-clock fields."""
    if isinstance(value, dict):
        return {k: without_wall(v) for k, v in value.items() if k != "wall_time_s"}
    if isinstance(value, list):
        return [without_wall(v) for v in value]
    return value


def small_study(tmp_path, name="py-jobs", t_end=0.2):
    """A quick study file on the shoulder (a failing variant included)."""
    study = {
        "name": name,
        "base": str(SHOULDER),
        "resolver": "qp",
        "qp_backend": "active_set",
        "seeds": [0, 1],
        "t_end_s": t_end,
        "variants": [
            {"name": "baseline"},
            {"name": "weak SUPSP", "capacity": {"SUPSP": 0.5}},
            {"name": "all at 5 %", "capacity": {"*": 0.05}},
        ],
    }
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(study))
    return path


def text_without_wall(text):
    return "\n".join(l for l in text.splitlines() if not l.strip().startswith('"wall_time_s"'))


def test_jobs_are_json_and_records_are_the_clis_runs_files(cli, tmp_path):
    path = small_study(tmp_path)
    cli("study", path, "--out", tmp_path / "cli", "--no-plots", "--jobs", 1)
    jobs = sinew.study_jobs(path)
    assert [j["index"] for j in jobs] == list(range(6))
    assert all(os.path.isabs(j["base"]) and j["fingerprint"] == jobs[0]["fingerprint"] for j in jobs)
    cli_files = sorted((tmp_path / "cli" / "runs").iterdir())
    for job, cli_file in zip(jobs, cli_files):
        # Through JSON text, as a job travels to a worker.
        record = sinew.run_job(json.loads(json.dumps(job)))
        assert without_wall(record) == without_wall(load_json(cli_file)), job["index"]
        # Written by sinew: the CLI's bytes but the wall clock.
        written = sinew.write_record(path, tmp_path / "py", record)
        assert written.name == cli_file.name
        assert text_without_wall(written.read_text()) == text_without_wall(cli_file.read_text())
    assert sinew.read_records(path, tmp_path / "py") == [load_json(f) for f in sorted((tmp_path / "py" / "runs").iterdir())]


def test_merged_records_give_the_clis_report_and_bad_records_are_named(cli, tmp_path):
    path = small_study(tmp_path)
    cli("study", path, "--out", tmp_path / "cli", "--no-plots", "--jobs", 1)
    records = [sinew.run_job(j) for j in reversed(sinew.study_jobs(path))]
    merged = sinew.merge_records(path, records, out=tmp_path / "merged")
    from_cli = load_json(tmp_path / "cli" / "study.json")
    assert without_wall(merged["report"]) == without_wall(from_cli)
    assert (tmp_path / "merged" / "study.csv").read_bytes() == (tmp_path / "cli" / "study.csv").read_bytes()
    assert without_wall(load_json(tmp_path / "merged" / "study.json")) == without_wall(from_cli)
    with pytest.raises(ValueError, match=r"records.*1 of 6 jobs are missing: 5 \(`all at 5 %` seed 1\)"):
        sinew.merge_records(path, records[1:])
    with pytest.raises(ValueError, match=r"records\[6\].*duplicated: also records\[1\]"):
        sinew.merge_records(path, records + [records[1]])
    foreign = [dict(r) for r in records]
    foreign[2]["fingerprint"] = "0123456789abcdef"
    with pytest.raises(ValueError, match=r"records\[2\]\.fingerprint.*different study"):
        sinew.merge_records(path, foreign)
    damaged = [dict(r) for r in records]
    del damaged[3]["tracking"]
    with pytest.raises(ValueError, match=r"records\[3\].*tracking"):
        sinew.merge_records(path, damaged)
    truncated = [dict(r) for r in records]
    truncated[4] = {k: v for k, v in truncated[4].items() if k in ("fingerprint", "index")}
    with pytest.raises(ValueError, match=r"records\[4\]"):
        sinew.merge_records(path, truncated)
    with pytest.raises(ValueError, match=r"<job>.*format"):
        sinew.run_job({**sinew.study_jobs(path)[0], "format": "something else"})


def test_a_process_pool_runs_the_study_to_the_in_process_report():
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        on_pool = sinew.run_study(ROTATOR_CUFF, executor=pool)
    in_process = sinew.run_study(ROTATOR_CUFF, jobs=2)
    assert without_wall(on_pool["report"]) == without_wall(in_process["report"])
    assert on_pool["rows"] == in_process["rows"] and on_pool["table"] == in_process["table"]


def test_a_multiprocessing_pool_with_apply_async_runs_the_study(tmp_path):
    path = small_study(tmp_path)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        result = sinew.run_study(path, executor=pool)
    assert without_wall(result["report"]) == without_wall(sinew.run_study(path)["report"])


class KillsOneWorker(concurrent.futures.Executor):
    """A process pool whose worker dies (os._exit) on job `index`: the pool breaks, and every
    job still pending on it fails with BrokenProcessPool."""

    def __init__(self, index):
        self.pool = concurrent.futures.ProcessPoolExecutor(2)
        self.index = index

    def submit(self, fn, job):
        if job["index"] == self.index:
            return self.pool.submit(os._exit, 3)
        return self.pool.submit(fn, job)

    def shutdown(self, wait=True, **kwargs):
        self.pool.shutdown(wait=wait)


def test_a_killed_worker_is_a_failed_record_and_one_call_reruns_what_failed(tmp_path):
    path = small_study(tmp_path, t_end=0.1)
    out = tmp_path / "out"
    with KillsOneWorker(2) as ex:
        first = sinew.run_study(path, executor=ex, out=out)
    report = first["report"]
    lost = [r for r in report["runs"] if not r["ok"] and "BrokenProcessPool" in r["reason"]]
    assert lost and report["complete"], "the lost jobs come back as failed records"
    assert any(r["index"] == 2 for r in lost)
    # Everything that arrived is in out/runs/, whole; nothing half-written.
    assert len(list((out / "runs").iterdir())) == 6
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    # One call runs the failed jobs again (the lost ones and the deterministic failure).
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        again = sinew.run_study(path, executor=pool, out=out, resume=True, retry_failed=True)
    assert without_wall(again["report"]) == without_wall(sinew.run_study(path)["report"])
    # Without retry_failed a resume reuses every record and runs nothing.
    class Refuses(concurrent.futures.Executor):
        def submit(self, fn, job):
            raise AssertionError(f"job {job['index']} should not run")

    resumed = sinew.run_study(path, executor=Refuses(), out=out, resume=True)
    assert without_wall(resumed["report"]) == without_wall(again["report"])
    # The list API: the jobs without an ok record.
    kept = [r for r in first["report"]["runs"] if r["ok"]]
    assert {j["index"] for j in sinew.study_jobs(path, done=kept)} == {r["index"] for r in first["report"]["runs"] if not r["ok"]}


def test_a_worker_with_other_files_returns_a_failed_record(tmp_path):
    base = tmp_path / "shoulder.json"
    base.write_text(SHOULDER.read_text())
    study = tmp_path / "s.json"
    study.write_text(json.dumps({"name": "s", "base": "shoulder.json", "t_end_s": 0.05, "variants": [{"name": "b"}]}))
    job = sinew.study_jobs(study)[0]
    base.write_text(SHOULDER.read_text() + "\n")
    record = sinew.run_job(job)
    assert not record["ok"] and "is not the study's" in record["reason"]


def test_dask_local_cluster_runs_the_bundled_study_to_the_clis_report(cli, tmp_path):
    distributed = pytest.importorskip("distributed", reason="pip install dask distributed")
    cli("study", ROTATOR_CUFF, "--out", tmp_path / "cli", "--no-plots", "--jobs", 2)
    from_cli = load_json(tmp_path / "cli" / "study.json")
    with distributed.LocalCluster(n_workers=3, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 3
            # The client's own futures interface, and its concurrent.futures executor.
            on_client = sinew.run_study(ROTATOR_CUFF, executor=client, out=tmp_path / "dask")
            with client.get_executor() as ex:
                on_executor = sinew.run_study(ROTATOR_CUFF, executor=ex)
            # The jobs ran in the workers' processes.
            pids = set(client.run(os.getpid).values())
            assert os.getpid() not in pids and len(pids) == 3
    for result in (on_client, on_executor):
        assert without_wall(result["report"]) == without_wall(from_cli)
    assert (tmp_path / "dask" / "study.csv").read_bytes() == (tmp_path / "cli" / "study.csv").read_bytes()
    for cli_file in (tmp_path / "cli" / "runs").iterdir():
        mine = tmp_path / "dask" / "runs" / cli_file.name
        assert text_without_wall(mine.read_text()) == text_without_wall(cli_file.read_text()), cli_file.name
    print(f"dask LocalCluster (3 worker processes): {len(on_client['report']['runs'])} jobs, report = CLI's")


def long_study(tmp_path):
    """A study of minutes if nothing stopped it: clarabel, RK4 at 1 ms, 60 s per run."""
    problem = json.loads(SHOULDER.read_text())
    problem["resolver"] = {"kind": "qp", "qp": {"backend": "clarabel"}}
    problem["simulation"]["integrator"] = "rk4"
    problem["simulation"]["dt_s"] = 0.001
    base = tmp_path / "slow.json"
    base.write_text(json.dumps(problem))
    study = {"name": "slow", "base": str(base), "t_end_s": 60.0, "seeds": [0, 1, 2, 3], "variants": [{"name": "b"}]}
    path = tmp_path / "slow_study.json"
    path.write_text(json.dumps(study))
    return path


def test_ctrl_c_stops_run_study_run_job_and_compare(tmp_path):
    # Regression (issue 30, item 4): run_study ignored Ctrl-C until it finished.
    path = long_study(tmp_path)
    out = tmp_path / "out"
    press_ctrl_c_until_stopped(lambda: sinew.run_study(path, jobs=2, out=out), 15.0)
    assert not list((out / "runs").glob("*.json")), "no interrupted job is written"
    job = sinew.study_jobs(path)[0]
    press_ctrl_c_until_stopped(lambda: sinew.run_job(job), 15.0)
    slow = tmp_path / "slow.json"
    press_ctrl_c_until_stopped(lambda: sinew.compare(slow, resolvers=["qp", "qp"], t_end=60.0), 15.0)


def test_ctrl_c_stops_static_opt_with_keyboard_interrupt(tmp_path):
    # Regression (issue 30, item 4): the interrupt was ignored until the end and then came
    # out as pyo3_runtime.PanicException ("Failed to access NumPy array API capsule"). 400 000
    # frames take about 15 s uninterrupted.
    frames = 400_000
    lines = ["Coordinates", "version=1", f"nRows={frames}", "nColumns=3", "inDegrees=yes", "endheader"]
    lines.append("time\tr_shoulder_elev\tr_elbow_flex")
    for k in range(frames):
        t = k * 0.001
        lines.append(f"{t:.3f}\t{10 + 5 * (k % 1000) / 1000:.4f}\t{60 + 20 * ((k // 1000) % 2):.4f}")
    motion = tmp_path / "long.mot"
    motion.write_text("\n".join(lines) + "\n")
    press_ctrl_c_until_stopped(lambda: sinew.static_opt(ARM26, motion), 5.0)
