"""refdem's gas: DPMFoam v1912's continuous phase on a uniform box mesh, coupled to the DEM.

The reference DEM (:mod:`dpmval.refdem`) reproduces DPMFoam's contact model; this package
adds the rest of DPMFoam for a box bed, read from its source, not reinvented
(docs/refdem-cfd.md lists every equation with the file and line it came from):

* :mod:`.mesh` the blockMesh box (cells, faces, the tet decomposition cellPoint uses);
* :mod:`.gas` the volume-fraction-weighted momentum and pressure equations of
  DPMFoam.C / UcEqn.H / pEqn.H with PIMPLE as the bed case's fvSolution sets it
  (1 outer, 2 pressure correctors, momentum predictor), Euler, linearUpwindV, Gauss
  linear, the case's boundary conditions;
* :mod:`.interp` the cellPoint interpolation (volPointInterpolation + tet weights);
* :mod:`.cloud` the coupled move-collide: ErgunWenYu drag with the Euler scheme,
  gravity with buoyancy, the rebound patch interaction, the semi-implicit momentum
  source (UTrans, UCoeff) and the particle-to-cell alpha;
* :mod:`.system` one DPMFoam time step of both.

It knows no scene: the bed scene runs on it through :mod:`dpmval.execution.refdem_bed`.
None of it is imported by the settle (``refdem.packing``), so the shipped packing's key
does not depend on it.
"""
