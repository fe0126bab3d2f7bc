"""refdem: a soft-sphere DEM that reproduces OpenFOAM v1912's collision models exactly.

pairSpringSliderDashpot / wallSpringSliderDashpot (:mod:`.contact`, with the moduli and
the sub-cycle rule from :mod:`dpmval.physics`), the move-collide leapfrog with
nSubCycles (:mod:`.integrate`), linked cells + Verlet list (:mod:`.cells`), settled
packings (:mod:`.packing`), a no-fluid pour (:mod:`.pour`; its DPMFoam twin is the
``pour`` scene), analytic checks (:mod:`.verify`), DPMFoam's stored impact traces for
the agreement test (:mod:`.reference`) and the source sets of its cache keys
(:mod:`.sources`). No CFD: optional gravity and a linear drag towards a uniform gas
velocity are the only body forces.

The core knows no scene: the collision scene runs on it through the execution layer's
adapter, :mod:`dpmval.execution.refdem`.
"""
