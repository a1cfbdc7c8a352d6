"""Shared helpers: the repository's problem files and the CLI to compare against."""

import json
import os
import shutil
import subprocess
import sys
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
