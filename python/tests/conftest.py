"""Shared helpers: the repository's problem files and the CLI to compare against."""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import _thread
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE_SOURCE = ROOT / "python"

# Test the installed package: `python -m pytest` inside python/ puts the source folder, whose
# `sinew/` has no compiled `_sinew`, first on sys.path. (After `maturin develop` it has one,
# and the source folder is the package.)
if not list((PACKAGE_SOURCE / "sinew").glob("_sinew*.so")) and not list((PACKAGE_SOURCE / "sinew").glob("_sinew*.pyd")):
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != PACKAGE_SOURCE]
PROBLEMS = ROOT / "problems"
SHOULDER = PROBLEMS / "shoulder.json"
PLANAR_ARM = PROBLEMS / "planar_arm.json"
ARM26 = PROBLEMS / "arm26.json"
ARM26_IK = ROOT / "tests" / "data" / "opensim" / "arm26_InverseKinematics.mot"

# Summary fields that measure wall-clock time: they differ between any two runs.
# (`wall_split_s`: where the command line's time went, in its summary.json only.)
TIMING = {"wall_time_s", "recording_wall_time_s", "mean_solve_us", "max_solve_us", "wall_split_s"}


def without_timing(value, also=frozenset()):
    """A summary (or any JSON value) without its wall-clock fields (and the keys in `also`)."""
    drop = TIMING | set(also)
    if isinstance(value, dict):
        return {k: without_timing(v, drop) for k, v in value.items() if k not in drop}
    if isinstance(value, list):
        return [without_timing(v, drop) for v in value]
    return value


def cli_command():
    """How to run the CLI: $SINEW_BIN, else `cargo run --release` at the repository root
    (a no-op build when it is up to date), else a built target/release/sinew."""
    if os.environ.get("SINEW_BIN"):
        return [os.environ["SINEW_BIN"]]
    if shutil.which("cargo"):
        return ["cargo", "run", "--release", "--quiet", "--"]
    built = ROOT / "target" / "release" / "sinew"
    if built.exists():
        return [str(built)]
    return None


@pytest.fixture(scope="session")
def cli():
    """Run the CLI with arguments; returns its stdout (fails the test on a non-zero exit)."""
    command = cli_command()
    if command is None:
        pytest.skip("neither cargo nor a built sinew binary is available to compare with")

    def run(*args):
        out = subprocess.run(command + [str(a) for a in args], cwd=ROOT, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        return out.stdout

    return run


def load_json(path):
    with open(path) as f:
        return json.load(f)


def press_ctrl_c_until_stopped(call, limit_s):
    """Run `call` while Ctrl-C is pressed every 0.5 s, as a user presses it again; it must raise
    KeyboardInterrupt (never a PanicException, never ignored) within `limit_s`; returns the
    time it took.

    Python keeps SIGINT ignored when it was started ignoring it (a background job of a
    non-interactive shell), so a handler is installed, which is what the call is tested
    against. It raises KeyboardInterrupt for the first press only: a later press lands while
    the call is unwinding from the first (its worker threads stopping) and would otherwise
    interrupt pytest itself. A call that swallowed the first press therefore runs on and
    fails the test."""
    delivered = []

    def handler(signum, frame):
        if not delivered:
            delivered.append(time.monotonic())
            raise KeyboardInterrupt

    stop = threading.Event()

    def press():
        while not stop.wait(0.5):
            _thread.interrupt_main()

    previous = signal.signal(signal.SIGINT, handler)
    presser = threading.Thread(target=press, daemon=True)
    start = time.monotonic()
    presser.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
    finally:
        stop.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)
    elapsed = time.monotonic() - start
    assert elapsed < limit_s, elapsed
    return elapsed
