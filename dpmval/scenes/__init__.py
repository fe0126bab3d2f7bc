"""Scenes: typed parameter sets that render to OpenFOAM cases (see :mod:`.base`)."""

from __future__ import annotations

import importlib

from dpmval.errors import ParameterError

# name -> "module:Class"; imported lazily so `dpmval doctor` stays fast
SCENES = {
    "collision": "dpmval.scenes.collision.scene:CollisionScene",
    "bed": "dpmval.scenes.bed.scene:BedScene",
    "pour": "dpmval.scenes.pour:PourScene",
    "ergun": "dpmval.scenes.ergun.scene:ErgunPointScene",
    "ergun-settle": "dpmval.scenes.ergun.scene:ErgunSettleScene",
    "bed-overlap": "dpmval.scenes.bed.scene:OverlapBedScene",
}


def get_scene(name: str):
    """An instance of the scene called ``name``."""
    if name not in SCENES:
        raise ParameterError("scene", name, "one of " + ", ".join(sorted(SCENES)))
    module, cls = SCENES[name].split(":")
    return getattr(importlib.import_module(module), cls)()
