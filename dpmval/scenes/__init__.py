"""Scenes: typed parameter sets that render to OpenFOAM cases (see :mod:`.base`)."""

from __future__ import annotations

import importlib

from dpmval.errors import ParameterError

# name -> "module:Class"; imported lazily so `dpmval doctor` stays fast
SCENES = {
    "collision": "dpmval.scenes.collision:CollisionScene",
    "bed": "dpmval.scenes.bed:BedScene",
    "pour": "dpmval.scenes.pour:PourScene",
    "ergun": "dpmval.scenes.ergun:ErgunPointScene",
    "ergun-settle": "dpmval.scenes.ergun:ErgunSettleScene",
    "bed-overlap": "dpmval.scenes.bed:OverlapBedScene",
}


def get_scene(name: str):
    """An instance of the scene called ``name``."""
    if name not in SCENES:
        raise ParameterError("scene", name, "one of " + ", ".join(sorted(SCENES)))
    module, cls = SCENES[name].split(":")
    return getattr(importlib.import_module(module), cls)()
