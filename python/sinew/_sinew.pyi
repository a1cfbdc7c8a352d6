"""Type hints of the compiled module ``sinew._sinew`` (re-exported by ``sinew``)."""

import os
from typing import Any, Dict, List, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str
#: Resolver names accepted by ``resolver=`` / ``resolvers=``: ``["pinv", "qp", "effort"]``.
RESOLVERS: List[str]

#: A problem or study: a path to its JSON file, or the JSON file as Python data.
Source = Union[str, "os.PathLike[str]", Dict[str, Any]]
FloatArray = npt.NDArray[np.float64]

class Run(TypedDict):
    """One simulation: N records (one per step plus the final state), n coordinates, m
    muscles. Angles in rad, SI otherwise."""

    t: FloatArray  # (N,) s
    q: FloatArray  # (N, n) rad
    qd: FloatArray  # (N, n) rad/s
    q_ref: FloatArray  # (N, n) rad, the reference
    tendon_length: FloatArray  # (N, m) m
    force: FloatArray  # (N, m) N
    activation: FloatArray  # (N, m) estimated activation
    u: FloatArray  # (N, m) m/s, CE shortening rate (the control input)
    V: FloatArray  # (N,) Lyapunov function
    Vdot_design: FloatArray  # (N,)
    Vdot_actual: FloatArray  # (N,)
    zeta_rate_error: FloatArray  # (N,) N·m/s
    residual: FloatArray  # (N,) N·m/s
    solve_us: FloatArray  # (N,) µs
    status: npt.NDArray[np.str_]  # (N,) "solved" | "saturated" | "failed"
    coordinates: List[str]  # n names, the column order of q, qd, q_ref
    muscles: List[str]  # m names, the column order of force, activation, u, tendon_length
    summary: Dict[str, Any]  # the CLI's summary.json

class Comparison(TypedDict):
    problem: str
    runs: List[Dict[str, Any]]  # compare.json's runs: one summary per resolver
    activation_rows: List[Dict[str, Any]]  # on a motion: static_opt and reference_sto rows
    table: str  # the tables the CLI prints
    results: List[Run]  # one run per resolver, in the same order

class Inspection(TypedDict):
    q: FloatArray  # (n,) rad
    qd: FloatArray  # (n,) rad/s
    coordinates: List[str]
    mass_matrix: FloatArray  # (n, n)
    coriolis: FloatArray  # (n,) c(q, q̇) = C(q, q̇) q̇, N·m
    gravity: FloatArray  # (n,) g(q), N·m
    total_mass: float  # kg
    kinetic_energy: float  # J
    potential_energy: float  # J
    muscles: List[Dict[str, Any]]  # name, length, length_rate, moment_arms, moment_arm_rates
    moment_arms: FloatArray  # (m, n) −∂L/∂q
    muscle_lengths: FloatArray  # (m,) m

class StudyResult(TypedDict):
    report: Dict[str, Any]  # the CLI's study.json
    table: str  # the text table the CLI prints
    rows: List[Dict[str, Any]]  # study.csv, one dict per variant × seed × muscle

def simulate(
    problem: Source,
    resolver: Optional[str] = None,
    seed: Optional[int] = None,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    motion: Optional[Union[str, "os.PathLike[str]"]] = None,
    lowpass_hz: Optional[float] = None,
    external_loads: Optional[Union[str, "os.PathLike[str]"]] = None,
    loads_lowpass_hz: Optional[float] = None,
    actuators: Optional[Sequence[Union[str, "os.PathLike[str]"]]] = None,
) -> Run:
    """Run one closed-loop simulation (``sinew simulate``).

    ``resolver`` (``"pinv"``, ``"qp"`` or ``"effort"``), ``seed``, ``t_end`` and ``dt`` (s) override the
    problem file's settings; ``None`` keeps the file's (pinv, seed 0, 5 s, 1 ms unless the
    file says otherwise). ``motion`` (an OpenSim ``.mot``/``.sto`` or a CSV with a header,
    columns matched by coordinate name) replaces the problem's reference, low-passed at
    ``lowpass_hz`` (zero-phase Butterworth, as OpenSim filters) when given; the run then lasts
    the motion, or to ``t_end`` in the motion's own clock (OpenSim's final time). ``external_loads`` (an OpenSim ExternalLoads file, e.g. ground
    reactions) joins the problem's loads, its data low-passed at ``loads_lowpass_hz`` if given
    (``--external-loads``, ``--loads-lowpass-hz``). The GIL is released during the run.

    Raises ``ValueError`` for bad input (the message names the file and field, e.g.
    ``<dict>: field `bodies[0].mass`: ...``) and ``RuntimeError`` when the run cannot be
    carried out (e.g. an initial posture the muscles cannot hold).
    """

def compare(
    problem: Source,
    resolvers: Optional[Sequence[str]] = None,
    seed: Optional[int] = None,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    motion: Optional[Union[str, "os.PathLike[str]"]] = None,
    lowpass_hz: Optional[float] = None,
    reference_sto: Optional[Union[str, "os.PathLike[str]"]] = None,
    external_loads: Optional[Union[str, "os.PathLike[str]"]] = None,
    loads_lowpass_hz: Optional[float] = None,
    actuators: Optional[Sequence[Union[str, "os.PathLike[str]"]]] = None,
) -> Comparison:
    """Run each resolver (default ``["pinv", "qp"]``) on the same problem and seed
    (``sinew compare``): compare.json's ``problem``, ``runs`` and ``activation_rows`` (on a
    motion: static optimization along it and the ``reference_sto`` table, with RMS
    differences per muscle), the ``table`` and per-run arrays in ``results``."""

def inspect(
    problem: Source,
    q: Sequence[float],
    qd: Optional[Sequence[float]] = None,
    deg: bool = False,
) -> Inspection:
    """Model quantities at one state (``sinew inspect --json``): q in rad, q̇ in rad/s
    (default 0), or degrees with ``deg=True``."""

class StaticOpt(TypedDict):
    t: FloatArray  # (F,) s, the motion's frames
    activation: FloatArray  # (F, m)
    force: FloatArray  # (F, m) N
    torque: FloatArray  # (F, n) inverse-dynamics torque, N·m (N for a translation)
    torque_residual: FloatArray  # (F,) max_j |Σ r F + D f − τ|, N·m
    reserve_torque: Optional[FloatArray]  # (F, n) the actuators' generalized force D f, else None
    actuator_control: Optional[FloatArray]  # (F, k) controls x, None without actuators
    actuator_force: Optional[FloatArray]  # (F, k) x · optimal_force (N·m or N)
    coordinates: List[str]
    muscles: List[str]
    actuators: List[str]  # the actuators' names, the columns of actuator_control/_force
    metabolics: Optional[FloatArray]  # (F, m + 1) W: each muscle, then the total; None if off
    summary: Dict[str, Any]  # the CLI's summary.json

def static_opt(
    problem: Source,
    motion: Union[str, "os.PathLike[str]"],
    lowpass_hz: Optional[float] = None,
    reserves: Optional[float] = None,
    reserve_weight: Optional[float] = None,
    external_loads: Optional[Union[str, "os.PathLike[str]"]] = None,
    loads_lowpass_hz: Optional[float] = None,
    t_start: Optional[float] = None,
    t_end: Optional[float] = None,
    actuators: Optional[Sequence[Union[str, "os.PathLike[str]"]]] = None,
    metabolics: Optional[str] = None,
) -> StaticOpt:
    """Static optimization along ``motion`` as OpenSim's StaticOptimization (``sinew
    static-opt``), in memory: inverse dynamics of the (low-passed) motion, then min Σ a²
    + Σ x² over activations and actuator controls, subject to Σ r F + D f = τ, a_min ≤ a ≤ 1
    and the control bounds at every frame. The problem's actuators act, then those of the
    OpenSim actuator files in ``actuators`` (``--actuators``); ``reserves`` adds a reserve
    actuator of that optimal force on every coordinate (control² weighted by
    ``reserve_weight``, default 1). The problem's loads and ``external_loads`` act: the
    muscles balance τ_ID − τ_ext. ``t_start``/``t_end`` are OpenSim's initial and final time.
    ``metabolics`` (``"umberger2010"``, the default, ``"bhargava2004"`` or ``"none"``): each
    frame's metabolic rates in W (excitation = activation, rigid tendon) as ``metabolics``
    (F, m + 1: each muscle, then the total with basal) and ``summary["metabolics"]``."""

class InverseDynamics(TypedDict):
    t: FloatArray  # (F,) s, the motion's frames
    generalized_force: FloatArray  # (F, n) N·m (rotations) or N, in `columns` order
    columns: List[str]  # OpenSim's <coordinate>_moment / _force, multibody-tree order
    summary: Dict[str, Any]  # the CLI's summary.json (floating_base: the pelvis residuals)

def inverse_dynamics(
    problem: Source,
    motion: Union[str, "os.PathLike[str]"],
    lowpass_hz: Optional[float] = None,
    external_loads: Optional[Union[str, "os.PathLike[str]"]] = None,
    loads_lowpass_hz: Optional[float] = None,
    t_start: Optional[float] = None,
    t_end: Optional[float] = None,
) -> InverseDynamics:
    """Inverse dynamics along ``motion`` as OpenSim's InverseDynamicsTool (``sinew
    inverse-dynamics``), in memory: τ = M q̈ + c + g − τ_ext at every frame, with the problem's
    loads and ``external_loads``."""

Path = Union[str, "os.PathLike[str]"]
#: A job as data (``study_jobs``): format, study, fingerprint, index, variant, seed, base,
#: base_fingerprint, run, patch; JSON-serialisable.
Job = Dict[str, Any]
#: A run record, as a ``runs/`` file of ``sinew study`` holds it.
Record = Dict[str, Any]

def run_study(
    study: Source,
    jobs: Optional[int] = None,
    out: Optional[Path] = None,
    resume: bool = False,
    retry_failed: bool = False,
) -> StudyResult:
    """Run a what-if weighting study (``sinew study``) in this process, on ``jobs`` threads
    (default: all cores): the ``report`` (study.json), the ``table`` and the study.csv
    ``rows``. With ``out``, records go to ``out/runs/`` and the report to ``out/`` as the CLI
    writes them; ``resume``/``retry_failed`` as ``--resume``/``--retry-failed``. (The
    package's ``sinew.run_study`` also takes ``executor=``.)"""

def study_jobs(study: Source, done: Optional[Sequence[Record]] = None) -> List[Job]:
    """The study's jobs as data, in job order, leaving out those with a record in ``done``."""

def run_job(job: Job) -> Record:
    """Run one job (on any machine with the same files): its record, ``ok`` or failed with the
    reason; never raises for a failed run."""

def failed_record(job: Job, reason: str) -> Record:
    """The failed record of ``job`` (e.g. its worker died) with ``reason``."""

def merge_records(
    study: Source, records: Sequence[Record], out: Optional[Path] = None, wall_time_s: Optional[float] = None
) -> StudyResult:
    """Merge gathered records into the study's report with ``sinew study-merge``'s checks
    (missing, duplicated, damaged or foreign records are a ``ValueError`` naming them)."""

def read_records(study: Source, out: Path) -> List[Record]:
    """The records of ``study`` in ``out/runs/``, in job order (other studies' passed over)."""

def write_record(study: Source, out: Path, record: Record) -> Path:
    """Write ``record`` to its file in ``out/runs/``, atomically; returns the file."""
