"""refdem: a soft-sphere DEM that reproduces OpenFOAM v1912's collision models exactly.

pairSpringSliderDashpot / wallSpringSliderDashpot (:mod:`.contact`), the move-collide
leapfrog with nSubCycles (:mod:`.integrate`; the rule itself in :mod:`.subcycles`, shared
with the collision scene's geometry), linked cells + Verlet list (:mod:`.cells`), the
impact scene backend (:mod:`.backend`, :mod:`.scene`, :mod:`.cases`; DPMFoam's stored
traces for the agreement test in :mod:`.reference`), settled packings (:mod:`.packing`),
a no-fluid pour (:mod:`.pour`; its DPMFoam twin is the ``pour`` scene) and analytic
checks (:mod:`.verify`). No CFD: optional gravity and a linear drag towards a uniform
gas velocity are the only body forces.
"""


def source_digest() -> str:
    """SHA-256 of the reference DEM's source: part of every cache key of a refdem result,
    so a change to the contact model or the integrator invalidates what it computed."""
    import hashlib
    from pathlib import Path

    h = hashlib.sha256()
    for module in sorted(Path(__file__).resolve().parent.glob("*.py")):
        h.update(module.name.encode() + b"\0" + module.read_bytes())
    return h.hexdigest()
