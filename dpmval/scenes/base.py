"""What every scene is: a typed parameter set, profiles, and a case rendered from templates.

A scene turns user input into a checked parameter dict (:meth:`Scene.resolve`), then into
an OpenFOAM case directory (:meth:`Scene.render`) from ``case_templates/<scene>/``: every
``*.j2`` file is rendered with Jinja2 ``StrictUndefined`` (a missing variable is an error,
not an empty string), other files are copied, and ``case.json`` records the parameters.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import stat
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, cast

import jinja2

from dpmval.cache import default_cache_dir
from dpmval.errors import ParameterError
from dpmval.foam.runner import run_app, run_solver
from dpmval.params import ParamSpec

# case_templates/ of the repository, installed as the package dpmval._templates (setup.py):
# found the same way in an editable install, a wheel or a plain install
# (files() is typed as a Traversable; for a regular on-disk package it is a pathlib.Path)
TEMPLATE_ROOT = Path(os.fspath(cast("os.PathLike[str]", resources.files("dpmval._templates"))))
PROFILES = ("smoke", "quick", "paper")
# initial fields live in case_templates/<scene>/0.orig (kept out of anything that looks
# like solver output) and are rendered into the case's 0/
INITIAL_TEMPLATE_DIR = "0.orig"


def foam_value(value: Any) -> str:
    """Format a Python value the way an OpenFOAM dictionary expects it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "(" + " ".join(foam_value(v) for v in value) + ")"
    if isinstance(value, float):
        return repr(value) if value != int(value) or abs(value) >= 1e16 else f"{value:.17g}"
    return str(value)


# how the templates are compiled (besides StrictUndefined and the loader)
JINJA_OPTIONS: dict[str, Any] = {"keep_trailing_newline": True, "trim_blocks": True,
                                 "lstrip_blocks": True, "autoescape": False}


@functools.cache
def make_environment(template_dir: Path) -> jinja2.Environment:
    """One Jinja environment per template folder: compiled templates are reused across
    cases (a 37-case suite otherwise spends most of a warm run recompiling them); Jinja
    still checks modification times, so edited templates are picked up. Across processes
    the compiled code is kept beside the result cache (Jinja's bytecode cache, keyed by
    the template's name and checked against its source's checksum): compiling a scene's
    templates costs a one-impact run ~40 ms of its ~0.5 s."""
    env = jinja2.Environment(
        bytecode_cache=KeptBytecode(_bytecode_dir()),
        # scene templates first, then shared includes ({% include "foam_header.j2" %})
        loader=jinja2.FileSystemLoader([str(template_dir), str(TEMPLATE_ROOT / "_common")]),
        undefined=jinja2.StrictUndefined, **JINJA_OPTIONS)
    env.filters["foam"] = foam_value
    return env


class KeptBytecode(jinja2.FileSystemBytecodeCache):
    """Jinja's bytecode cache whose folder may vanish or refuse writes (a pruned or
    read-only cache): the compiled code is then not kept, and the render goes on."""

    def load_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except OSError:  # no folder (or a file in its place): compiled afresh
            pass

    def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            os.makedirs(self.directory, exist_ok=True)
            super().dump_bytecode(bucket)
        except OSError:
            pass


def _bytecode_dir() -> str:
    """The templates' compiled code folder. Jinja checks a template's source and the
    Python version, not the options it was compiled with: they and Jinja's version name
    the folder."""
    made_by = f"{jinja2.__version__}:{sorted(JINJA_OPTIONS.items())}:StrictUndefined"
    digest = hashlib.sha256(made_by.encode()).hexdigest()[:16]
    return str(default_cache_dir() / "templates" / digest)


def render_tree(template_dir: Path, case_dir: Path, context: Mapping[str, Any]) -> list[Path]:
    """Render ``template_dir`` into ``case_dir``; returns the files written."""
    env = make_environment(template_dir)
    written: list[Path] = []
    for src in sorted(template_dir.rglob("*")):
        if src.is_dir():
            continue
        rel = template_name = src.relative_to(template_dir)
        if src.name.startswith("_"):  # partials, only included by other templates
            continue
        if rel.parts[0] == INITIAL_TEMPLATE_DIR:  # OpenFOAM's convention: 0.orig -> 0
            rel = Path("0", *rel.parts[1:])
        if rel.suffix == ".j2":
            dest = case_dir / rel.with_suffix("")
            dest.parent.mkdir(parents=True, exist_ok=True)
            text = env.get_template(template_name.as_posix()).render(**context)
            dest.write_text(text, encoding="utf-8")
        else:
            dest = case_dir / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)
        if dest.name.startswith("All") or os.access(src, os.X_OK):
            dest.chmod(dest.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        written.append(dest)
    return written


class Scene:
    """Base class: subclasses set ``name``, ``spec``, ``profiles`` and implement hooks."""

    name: ClassVar[str]
    spec: ClassVar[ParamSpec]
    profiles: ClassVar[dict[str, dict[str, Any]]] = {p: {} for p in PROFILES}
    #: bump when the metrics or the case layout change, so cached results are invalidated
    result_version: ClassVar[str] = "1"

    @property
    def template_dir(self) -> Path:
        return TEMPLATE_ROOT / self.name

    def resolve(self, overrides: Mapping[str, Any] | None = None,
                profile: str | None = None) -> dict[str, Any]:
        """Checked parameters: defaults <- profile <- overrides; then cross-checks."""
        layers: list[Mapping[str, Any]] = []
        if profile is not None:
            if profile not in self.profiles:
                raise ParameterError("profile", profile,
                                     "one of " + ", ".join(sorted(self.profiles)))
            layers.append(self.profiles[profile])
        layers.append(dict(overrides or {}))
        params = self.spec.resolve(*layers)
        self.check(params)
        return params

    def check(self, params: dict[str, Any]) -> None:
        """Cross-parameter checks (e.g. particle inside domain); raise ParameterError."""

    def context(self, params: dict[str, Any]) -> dict[str, Any]:
        """Template variables; by default the parameters themselves."""
        return dict(params)

    def write_extra(self, params: dict[str, Any], case_dir: Path) -> None:
        """Write files that are not templates (e.g. particle positions)."""

    def run_case(self, case_dir: Path, params: dict[str, Any], *, np: int = 1,
                 timeout: float | None = None, progress: bool = True,
                 backend: str = "openfoam") -> None:
        """blockMesh, then DPMFoam (decomposed over ``np`` ranks when ``np > 1``)."""
        if backend != "openfoam":
            raise ParameterError("backend", backend, f"'openfoam' for scene {self.name}")
        run_app(case_dir, "blockMesh", progress=False, timeout=timeout)
        run_solver(case_dir, "DPMFoam", np=np, timeout=timeout, progress=progress)

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        """Metrics (JSON-able dict) and arrays of a finished run."""
        raise NotImplementedError(f"scene {self.name} does not define collect()")

    def render(self, params: dict[str, Any], case_dir: Path | str) -> Path:
        """Write a complete, hand-runnable OpenFOAM case (with ``Allrun`` and ``case.json``)."""
        case_dir = Path(case_dir)
        if case_dir.exists():
            shutil.rmtree(case_dir)
        case_dir.mkdir(parents=True)
        render_tree(self.template_dir, case_dir, self.context(params))
        self.write_extra(params, case_dir)
        meta = {"scene": self.name, "result_version": self.result_version,
                "parameters": params}
        (case_dir / "case.json").write_text(json.dumps(meta, indent=2, sort_keys=True,
                                                       default=list) + "\n", encoding="utf-8")
        return case_dir

