"""What made a result: the source tree's commit, the software versions, the machine, the
floating-point environment.

Every benchmark row and every run of a results folder's manifest carries these, so a
number can be traced to its code and compared only with rows that can agree:

    source_revision()   {"commit": 40-hex str or None, "dirty": bool or None}; None when
                        git is absent or the package is installed (not a checkout)
    software_versions() Python, this package, drake, mujoco, numpy, scipy, ray, and "git"
    machine_info()      platform, CPUs, memory
    fp_environment()    numpy's BLAS as threadpoolctl reports it (library, version, the
                        kernel it chose for this processor, its threads), the OpenBLAS
                        variables that steer the kernel choice, and the CPU model
    engine_version(e)   the installed version of simulator `e` (what a row records)

The same code and plans give other rows under another BLAS kernel (OpenBLAS picks it
from the processor, or from OPENBLAS_CORETYPE): rows are comparable when their commit,
engine version and fp_env kernel agree. The variables are recorded, never set here.
"""

from __future__ import annotations

import functools
import os
import pathlib
import platform
import subprocess
from importlib import metadata

PACKAGE = "coorgrasp-drake"
# The variables that make OpenBLAS choose another kernel or blocking (recorded only).
OPENBLAS_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
FP_ENV_KEYS = ("blas", "blas_version", "kernel", "blas_threads", "blas_library",
               *OPENBLAS_VARIABLES, "cpu_model")


def package_version(distribution: str = PACKAGE) -> str | None:
    """The installed version of `distribution`, None if it is not installed."""
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _checkout_root() -> pathlib.Path | None:
    """The source checkout this code runs from, or None (an installed, non-editable copy)."""
    from coorgrasp_drake._source_tree import checkout_root  # the layer mapping's own test

    return checkout_root()


def _git(root: pathlib.Path, *args: str) -> str:
    """git's output in `root`; GIT_OPTIONAL_LOCKS=0: reading the revision never writes the
    checkout (no index refresh, so no index.lock left by a process killed meanwhile)."""
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=20,
                          check=True, env={**os.environ, "GIT_OPTIONAL_LOCKS": "0"}).stdout.strip()


@functools.cache
def source_revision() -> dict:
    """The checkout's commit and whether tracked files differ from it (once per process).

    {"commit": None, "dirty": None} when the code is not run from a git checkout (an
    installed copy: its package version identifies it), or git is missing.
    """
    root = _checkout_root()
    unknown = {"commit": None, "dirty": None}
    if root is None:
        return unknown
    try:
        if pathlib.Path(_git(root, "rev-parse", "--show-toplevel")).resolve() != root.resolve():
            return unknown  # the package sits inside some other repository
        commit = _git(root, "rev-parse", "HEAD")
        dirty = _git(root, "status", "--porcelain", "--untracked-files=no") != ""
    except (OSError, subprocess.SubprocessError):
        return unknown
    return {"commit": commit, "dirty": dirty}


def software_versions() -> dict:
    """Versions of Python, this package and the simulators and numeric libraries, and the
    source tree's revision under "git"."""
    names = (PACKAGE, "drake", "mujoco", "numpy", "scipy", "threadpoolctl", "ray")
    return {"python": platform.python_version(), **{name: package_version(name) for name in names},
            "git": dict(source_revision())}


def engine_version(engine: str) -> str:
    """The version of simulator `engine` installed here, as its adapter records it in rows."""
    if engine == "mujoco":
        import mujoco  # the adapter's own source of the version (sims/engines/mujoco.py)

        return mujoco.__version__
    return package_version(engine) or ""


def machine_info() -> dict:
    """Platform, CPU count (and the CPUs this process may use), memory in GB."""
    info = {"platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor(), "node": platform.node(),
            "cpu_count": os.cpu_count(), "cpu_model": cpu_model()}
    if hasattr(os, "sched_getaffinity"):
        info["usable_cpus"] = len(os.sched_getaffinity(0))
    try:
        meminfo = pathlib.Path("/proc/meminfo").read_text().split()
        info["memory_gb"] = round(int(meminfo[meminfo.index("MemTotal:") + 1]) / 2**20, 2)
    except (OSError, ValueError, IndexError):
        info["memory_gb"] = None
    return info


def cpu_model() -> str | None:
    """The processor's model name (Linux /proc/cpuinfo), None where it cannot be read."""
    try:
        text = pathlib.Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return platform.processor() or None
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("model name", "Model", "cpu model"):
            return value.strip() or None
    return platform.processor() or None


def numpy_blas() -> dict | None:
    """threadpoolctl's entry of the BLAS numpy loaded (None if it reports none)."""
    import numpy  # noqa: F401 - loads numpy's BLAS so that threadpoolctl sees it
    from threadpoolctl import threadpool_info

    blas = [entry for entry in threadpool_info() if entry.get("user_api") == "blas"]
    ours = [entry for entry in blas if "numpy" in (entry.get("filepath") or "")]
    return (ours or blas or [None])[0]


def fp_environment() -> dict:
    """What decides this process's floating-point results beyond the code: numpy's BLAS
    (its internal API, version, the kernel it chose, its thread count, the library file),
    the OpenBLAS variables (as set, None if unset) and the CPU model. Keys: FP_ENV_KEYS."""
    blas = numpy_blas() or {}
    filepath = blas.get("filepath")
    return {"blas": blas.get("internal_api"), "blas_version": blas.get("version"),
            "kernel": blas.get("architecture"), "blas_threads": blas.get("num_threads"),
            "blas_library": os.path.basename(filepath) if filepath else None,
            **{name: os.environ.get(name) for name in OPENBLAS_VARIABLES},
            "cpu_model": cpu_model()}


@functools.cache
def process_fp_environment() -> dict:
    """fp_environment() of this process, computed once (a worker calls it after limiting
    its BLAS threads, so `blas_threads` is what its episodes ran with)."""
    return fp_environment()


def row_provenance(engine: str) -> dict:
    """What each row records of the code and process that made it: commit, dirty, the
    package version, the engine's installed version and this process's fp_env."""
    return {**source_revision(), "package_version": package_version(),
            "engine_version": engine_version(engine), "fp_env": process_fp_environment()}
