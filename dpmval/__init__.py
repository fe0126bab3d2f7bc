"""dpmval: validate OpenFOAM's CFD-DEM solver DPMFoam against Fernandes et al. (2018)."""

__version__ = "0.1.0"
