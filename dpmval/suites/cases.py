"""Cases of any registered scene: one (``dpmval run``) or a cartesian sweep of it
(``dpmval slurm submit``), resolved against the scene's spec and profile before anything
is rendered."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

from dpmval.errors import ParameterError
from dpmval.execution import CaseJob
from dpmval.scenes import get_scene


def resolve_case(scene_name: str, overrides: dict[str, Any], *, np: int | None = None,
                 profile: str | None = None) -> tuple[Any, dict[str, Any]]:
    """The scene and its parameters: ``overrides`` on ``profile`` (``np`` when the scene
    has ranks)."""
    scene = get_scene(scene_name)
    overrides = dict(overrides)
    if np is not None and "np" in scene.spec:
        overrides["np"] = np
    return scene, scene.resolve(overrides, profile=profile)


def case_folder(out: Path, scene: Any, profile: str | None) -> Path:
    """Where ``dpmval run`` puts a scene's case: ``OUT/<scene>-<profile or custom>``."""
    return Path(out) / f"{scene.name}-{profile or 'custom'}"


def sweep_points(items: list[str]) -> list[dict[str, str]]:
    """``["a=1,2", "b=x,y"]`` -> the 4 combinations as assignment dicts."""
    axes = []
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not values:
            raise ParameterError("sweep", item, "NAME=V1,V2,...")
        axes.append([(name.strip(), v.strip()) for v in values.split(",")])
    return [dict(combo) for combo in itertools.product(*axes)] if axes else [{}]


def sweep_jobs(scene_name: str, overrides: dict[str, Any], sweep: list[str], out: Path, *,
               profile: str | None = None, np: int | None = None, force: bool = False,
               timeout: float | None = None) -> list[CaseJob]:
    """One job per point of ``sweep`` (``NAME=V1,V2,...`` items), each case in
    ``OUT/<scene>-<point>``."""
    scene = get_scene(scene_name)
    base = dict(overrides)
    if np is not None and "np" in scene.spec:
        base["np"] = np
    jobs = []
    for point in sweep_points(sweep):
        params = scene.resolve({**base, **point}, profile=profile)
        tag = "-".join(f"{k}={v}" for k, v in point.items()) or (profile or "custom")
        jobs.append(CaseJob(scene=scene.name, params=params,
                            case_dir=Path(out) / f"{scene.name}-{tag}",
                            np=int(params.get("np", 1)), force=force, timeout=timeout,
                            label=tag))
    return jobs
