"""physics: the facts of the contact model every other package uses (plain Python).

:mod:`.contact` holds each of them once: OpenFOAM's effective moduli E* and G*, the Hertz
contact (stiffness, force, overlap, the closed-form impact with the exact contact-time
constant), restitution <-> damping alpha, and the collision sub-cycle rule. It imports
nothing from dpmval, so every layer can use it.
"""

from dpmval.physics.contact import (
    HERTZ_TC,
    OF_SUBCYCLE_COEFF,
    VSMALL,
    HertzImpact,
    alpha_from_restitution,
    hertz_force,
    hertz_impact,
    hertz_overlap,
    hertz_stiffness,
    pair_e_star,
    pair_g_star,
    pair_sub_cycles,
    restitution_from_alpha,
    sub_cycle_count,
    sub_cycles,
    wall_e_star,
    wall_g_star,
    wall_sub_cycles,
)

__all__ = [
    "HERTZ_TC", "OF_SUBCYCLE_COEFF", "VSMALL", "HertzImpact", "alpha_from_restitution",
    "hertz_force", "hertz_impact", "hertz_overlap", "hertz_stiffness", "pair_e_star",
    "pair_g_star", "pair_sub_cycles", "restitution_from_alpha", "sub_cycle_count",
    "sub_cycles", "wall_e_star", "wall_g_star", "wall_sub_cycles",
]
