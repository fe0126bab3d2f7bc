"""What every scene is: a typed parameter set, profiles, and a case rendered from templates.

A scene turns user input into a checked parameter dict (:meth:`Scene.resolve`), then into
an OpenFOAM case directory (:meth:`Scene.render`) from ``case_templates/<scene>/``: every
``*.j2`` file is rendered with Jinja2 ``StrictUndefined`` (a missing variable is an error,
not an empty string), other files are copied, and ``case.json`` records the parameters.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import shutil
import stat
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, cast

from dpmval.errors import ParameterError
from dpmval.foam.runner import run_app, run_solver
from dpmval.params import ParamSpec
from dpmval.scenes import rendered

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


def _plan(template_dir: Path) -> list[tuple[Path, str, bool]]:
    """What rendering ``template_dir`` writes: (source, the case file's relative name,
    rendered as a template), partials (``_*``, only included) left out."""
    plan = []
    for src in sorted(template_dir.rglob("*")):
        if src.is_dir() or src.name.startswith("_"):
            continue
        rel = src.relative_to(template_dir)
        if rel.parts[0] == INITIAL_TEMPLATE_DIR:  # OpenFOAM's convention: 0.orig -> 0
            rel = Path("0", *rel.parts[1:])
        template = rel.suffix == ".j2"
        plan.append((src, (rel.with_suffix("") if template else rel).as_posix(), template))
    return plan


@functools.cache
def _renderer() -> str:
    """What renders besides the templates and the context: this module (its filter, the
    file layout), the Jinja options and environment (:mod:`dpmval.scenes.templating`)
    and Jinja's own version, found without importing Jinja."""
    spec = importlib.util.find_spec("jinja2")
    parts = [Path(__file__), Path(__file__).with_name("templating.py"),
             Path(spec.origin) if spec and spec.origin else None]
    h = hashlib.sha256()
    for path in parts:
        h.update(path.read_bytes() if path is not None else b"no jinja2")
    return h.hexdigest()


def render_tree(template_dir: Path, case_dir: Path, context: Mapping[str, Any]) -> list[Path]:
    """Render ``template_dir`` into ``case_dir``; returns the files written.

    A rendering done before (the same templates, includes, context and renderer) is
    written from its kept, verified files (:mod:`dpmval.scenes.rendered`) without
    importing Jinja."""
    plan = _plan(template_dir)
    common = TEMPLATE_ROOT / "_common"
    sources = [src for src, _, _ in plan] + sorted(p for p in common.rglob("*") if p.is_file())
    key = rendered.render_key(sources, TEMPLATE_ROOT, _renderer(), context)
    kept = rendered.restore(key) if key else None
    if kept is not None and set(kept) != {name for _, name, _ in plan}:
        kept = None  # pragma: no cover - the key holds the plan's names
    env = None
    written: list[Path] = []
    for src, name, template in plan:
        dest = case_dir / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        if kept is not None:
            dest.write_bytes(kept[name])
        elif template:
            if env is None:
                from dpmval.scenes import templating  # heavy (jinja2): a render not kept

                env = templating.make_environment(template_dir, common, foam_value)
            rel = src.relative_to(template_dir).as_posix()
            dest.write_text(env.get_template(rel).render(**context), encoding="utf-8")
        else:
            shutil.copyfile(src, dest)
        if dest.name.startswith("All") or os.access(src, os.X_OK):
            dest.chmod(dest.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        written.append(dest)
    if key and kept is None:
        rendered.keep(key, case_dir, [name for _, name, _ in plan])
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

