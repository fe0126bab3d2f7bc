"""Find and describe the OpenFOAM installation dpmval drives.

Two layouts are supported: Debian's package (binaries on PATH, project files under
``/usr/share/openfoam``, which every utility needs as ``WM_PROJECT_DIR``) and an already
sourced environment from a user's own build (``WM_PROJECT_DIR`` set by its ``bashrc``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
import shutil
import subprocess
from dataclasses import asdict, dataclass, field
from pathlib import Path

from dpmval.errors import FoamNotFound
from dpmval.outdir import write_atomic

DEBIAN_PROJECT_DIR = Path("/usr/share/openfoam")
SOLVER = "DPMFoam"


@dataclass(frozen=True)
class FoamEnv:
    """What dpmval needs to know to launch OpenFOAM applications."""

    project_dir: Path
    version: str  # e.g. "v1912"
    build: str  # e.g. "OPENFOAM=1912 patch=200626"
    solver_path: Path
    mpirun: Path | None
    cores: int
    env: dict[str, str] = field(repr=False, compare=False)

    def app_path(self, app: str) -> str:
        path = shutil.which(app, path=self.env.get("PATH"))
        if path is None:
            raise FoamNotFound(f"OpenFOAM application '{app}' is not on PATH "
                               f"(installation at {self.project_dir})")
        return path

    def describe(self) -> dict[str, object]:
        info = asdict(self)
        info.pop("env")
        return {k: str(v) if isinstance(v, Path) else v for k, v in info.items()}


def usable_cores() -> int:
    """Cores this process may use (affinity-aware)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def _base_environment() -> dict[str, str]:
    env = dict(os.environ)
    if not env.get("WM_PROJECT_DIR"):
        env["WM_PROJECT_DIR"] = str(DEBIAN_PROJECT_DIR)
    # Open MPI refuses to run as root unless told twice; dpmval runs in containers as root.
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    # Quiet Open MPI's warnings about missing high-speed fabrics in containers.
    env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    return env


def _libraries(solver: str, env: dict[str, str]) -> list[str]:
    """The shared libraries ``solver`` loads (``ldd``; [] when ldd is missing or fails)."""
    try:
        out = subprocess.run(["ldd", solver], env=env, capture_output=True,
                             encoding="utf-8", timeout=60, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired):
        return []
    return sorted(set(re.findall(r"=>\s*(/\S+)", out.stdout))) if out.returncode == 0 else []


def _stamps(paths: list[str]) -> dict[str, list[int]] | None:
    """Size, modification time and inode of each file (None if one is gone): what a
    package upgrade or a rebuild changes."""
    try:
        return {p: [(st := os.stat(p)).st_size, st.st_mtime_ns, st.st_ino] for p in paths}
    except OSError:
        return None


def _build_memo(solver: str, env: dict[str, str]) -> Path:
    """Where the build line of this solver, as found through this environment, is kept."""
    # the result cache's module imports numpy (~0.15 s): not at the CLI's start-up, which
    # imports this module through the runner
    from dpmval.cache import default_cache_dir  # heavy (numpy): only when a memo is read

    where = "\0".join([os.path.realpath(solver), env.get("LD_LIBRARY_PATH", ""),
                       env.get("WM_PROJECT_DIR", "")])
    name = hashlib.sha256(where.encode()).hexdigest()[:24]
    return default_cache_dir() / "foam-build" / f"{name}.json"


def _probe_build(solver: str, env: dict[str, str]) -> str:
    """The solver's build line, which every OpenFOAM result's cache key carries.

    Asking the solver (``-help`` loads its ~60 libraries: 0.1-0.4 s) is a third of a
    one-impact run's cost, so the answer is kept beside the result cache with the size,
    time and inode of the solver and of every library it loads, and reused only while
    they all still match (an upgrade or a rebuild of any of them asks again)."""
    memo = _build_memo(solver, env)
    try:
        kept = json.loads(memo.read_text(encoding="utf-8"))
        if kept["stamps"] and _stamps(list(kept["stamps"])) == kept["stamps"]:
            return str(kept["build"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    build = _ask_build(solver, env)
    stamps = _stamps([os.path.realpath(solver), *_libraries(solver, env)])
    if stamps and len(stamps) > 1:  # the libraries are known: the answer can be verified
        try:
            write_atomic(memo, json.dumps({"build": build, "stamps": stamps}))
        except OSError:  # a read-only cache: ask again next time
            pass
    return build


def _ask_build(solver: str, env: dict[str, str]) -> str:
    """Ask the solver for its build line; `-help` prints it without a case."""
    try:
        out = subprocess.run([solver, "-help"], env=env, capture_output=True,
                             encoding="utf-8", timeout=60, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FoamNotFound(f"{solver} found but could not be started: {exc}") from exc
    text = out.stdout + out.stderr
    # v1912 prints "Using: OpenFOAM- (1912) ..." and "Build:  (patch=200626)".
    api = re.search(r"Using:\s*OpenFOAM-\S*\s*\((\d+)\)", text)
    patch = re.search(r"patch=(\d+)", text)
    if api:
        return f"OPENFOAM={api.group(1)}" + (f" patch={patch.group(1)}" if patch else "")
    match = re.search(r"Build\s*:\s*(.+)", text)
    return match.group(1).strip() if match else "unknown"


def _version_from(build: str, project_dir: Path) -> str:
    match = re.search(r"OPENFOAM=(\d+)", build)
    if match:
        return "v" + match.group(1)
    api = project_dir / "META-INFO" / "api-info"
    if api.is_file():
        m = re.search(r"api=(\d+)", api.read_text(encoding="utf-8"))
        if m:
            return "v" + m.group(1)
    return build.split()[0] if build else "unknown"


@functools.lru_cache(maxsize=1)
def find_foam() -> FoamEnv:
    """Locate OpenFOAM with DPMFoam, or raise :class:`FoamNotFound` saying what was found."""
    env = _base_environment()
    project_dir = Path(env["WM_PROJECT_DIR"])
    solver = shutil.which(SOLVER, path=env.get("PATH"))
    if solver is None:
        found = []
        for other in ("denseParticleFoam", "simpleFoam", "blockMesh"):
            path = shutil.which(other, path=env.get("PATH"))
            if path:
                found.append(f"{other} at {path}")
        if any(f.startswith("denseParticleFoam") for f in found):
            raise FoamNotFound(
                "found an OpenFOAM without DPMFoam (" + "; ".join(found) + "): this is the "
                "openfoam.org line where DPMFoam became denseParticleFoam with a different "
                "case layout. dpmval validates the ESI/openfoam.com DPMFoam (v1912 as in "
                "Debian's 'openfoam' package).")
        what = "; ".join(found) if found else "no OpenFOAM applications on PATH"
        raise FoamNotFound(
            f"DPMFoam not found ({what}). Install Debian's package as root: "
            "apt-get update && apt-get install -y openfoam  (or source your own "
            "OpenFOAM's etc/bashrc). `make test` / `make validate` do this for you.")
    if not (project_dir / "etc" / "controlDict").is_file():
        raise FoamNotFound(
            f"WM_PROJECT_DIR={project_dir} has no etc/controlDict; OpenFOAM utilities fail "
            "with \"Could not find mandatory etc entry 'controlDict'\". Set WM_PROJECT_DIR "
            f"to the installation's project directory (Debian: {DEBIAN_PROJECT_DIR}).")
    build = _probe_build(solver, env)
    mpirun = shutil.which("mpirun", path=env.get("PATH"))
    return FoamEnv(
        project_dir=project_dir,
        version=_version_from(build, project_dir),
        build=build,
        solver_path=Path(solver),
        mpirun=Path(mpirun) if mpirun else None,
        cores=usable_cores(),
        env=env,
    )
