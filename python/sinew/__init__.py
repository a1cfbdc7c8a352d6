"""sinew: backstepping control of muscle-driven musculoskeletal models, from Python.

The same Rust core as the ``sinew`` command-line tool, called in-process::

    import sinew
    run = sinew.simulate("problems/shoulder.json", resolver="qp", seed=0)
    run["activation"]          # numpy array, one row per record, one column per muscle
    run["summary"]             # the CLI's summary.json as Python data

Functions: :func:`simulate` (also along an OpenSim motion), :func:`compare`, :func:`inspect`,
:func:`run_study`, :func:`static_opt` (OpenSim-style static optimization along a motion),
:func:`inverse_dynamics` (OpenSim-style inverse dynamics along a motion). Wherever a function
takes ``motion=`` it also takes ``external_loads=`` (an OpenSim ExternalLoads file, e.g. the
ground reactions of a walk) and ``loads_lowpass_hz=``.

Studies beyond one process: :func:`study_jobs` gives a study's jobs as data, :func:`run_job`
runs one anywhere the same files are, :func:`merge_records` merges the records (the checks of
``sinew study-merge``); ``run_study(study, executor=...)`` runs a study on any executor (a
``concurrent.futures`` pool, a dask ``Client``, a ray ``Pool``), :func:`read_records` and
:func:`write_record` keep records in a folder as ``sinew study --out`` does, and
:func:`failed_record` makes the record of a job whose worker died.

A problem (or study) is a path (``str`` or ``os.PathLike``) or a ``dict`` holding the JSON
file as Python data (numpy arrays inside are converted). A dict is called ``<dict>`` in error
messages, and the relative paths inside it (reference tables, a study's ``base``) resolve
against the working directory. Bad input raises ``ValueError`` with the CLI's message (file,
field, reason); a run that cannot be carried out raises ``RuntimeError``. The GIL is released
while a run goes on, so runs in threads proceed in parallel.
"""

try:
    from ._sinew import (
        RESOLVERS,
        __version__,
        compare,
        failed_record,
        inspect,
        inverse_dynamics,
        merge_records,
        read_records,
        run_job,
        simulate,
        static_opt,
        study_jobs,
        write_record,
    )
except ModuleNotFoundError as e:  # pragma: no cover - a set-up mistake, not a code path
    if e.name != __name__ + "._sinew":
        raise
    raise ImportError(
        "sinew's compiled extension sinew._sinew is missing: this imports the source folder "
        f"{__path__[0]}, not an installed package. Install with `pip install ./python` and "
        "import from another folder, or build in place with `maturin develop` in python/."
    ) from e

from ._study import run_study

__all__ = [
    "RESOLVERS",
    "__version__",
    "compare",
    "failed_record",
    "inspect",
    "inverse_dynamics",
    "merge_records",
    "read_records",
    "run_job",
    "run_study",
    "simulate",
    "static_opt",
    "study_jobs",
    "write_record",
]
