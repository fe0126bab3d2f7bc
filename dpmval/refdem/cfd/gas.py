"""DPMFoam v1912's continuous phase for the bed case: one PIMPLE time step.

A transcription of applications/solvers/lagrangian/DPMFoam/{DPMFoam.C, UcEqn.H, pEqn.H}
for the bed's fvSchemes/fvSolution (Euler; ``div(alphaPhi.air,U.air)`` Gauss
linearUpwindV with the default Gauss linear gradient; laminar Stokes stress
``-div(alpha nu dev2(T(grad U))) - laplacian(alpha nu, U)``; 1 outer corrector, 2
pressure correctors, momentum predictor, no relaxation, no non-orthogonal correction) and
its boundary conditions (U: symmetry front/back, noSlip walls, interstitialInletVelocity
bottom, pressureInletOutletVelocity top; p: symmetry, fixedFluxPressure walls and bottom,
fixedValue 0 top). The linear systems are solved to round-off (:mod:`.linsolve`), where
the case's GAMG and smoothSolver stop at their tolerances. Every equation's source line is in
docs/refdem-cfd.md.

Units as in DPMFoam: p is kinematic (p/rho_c), the cloud's momentum source is divided by
rho_c. ``U`` is ``(3, nz, ny, nx)``; boundary values ``Ub[(d, side)]`` are ``(3, layer)``;
face fields are +d oriented (:mod:`.mesh`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpmval.refdem.cfd import fv
from dpmval.refdem.cfd import gaskern as gk
from dpmval.refdem.cfd.fv import SIDES, boundary_cells, boundary_face, faces
from dpmval.refdem.cfd.linsolve import GS_TOLERANCE, BandedSPD
from dpmval.refdem.cfd.mesh import PATCHES, BoxMesh


@dataclass
class GasState:
    """What DPMFoam keeps between steps: U (with its boundary values), p and the
    fixedFluxPressure gradients, the flux phi, alpha, and whether a step has run (the old
    time of alpha, U and phi is created on first use: in the first step it equals the
    new value; GeometricField::oldTime)."""

    U: np.ndarray
    Ub: dict[tuple[int, int], np.ndarray]
    p: np.ndarray
    pgrad: dict[tuple[int, int], np.ndarray]    # outward snGrad of fixedFluxPressure patches
    phi: list[np.ndarray]
    alpha: np.ndarray
    steps: int = 0


class GasSolver:
    """The bed's gas: ``advance`` is DPMFoam.C lines 96-135 after ``kinematicCloud.evolve()``."""

    def __init__(self, mesh: BoxMesh, *, dt: float, nu: float, rho: float,
                 g: tuple[float, float, float], inlet_velocity: float,
                 alpha_max: float = 0.99):
        self.mesh = mesh
        self.topo = fv.Topology(mesh)
        self.dt = dt
        self.nu = nu
        self.rho = rho
        self.g = np.asarray(g, float)
        self.u_in = inlet_velocity
        # createFields.H 138-145: alphacMin = 1 - alphaMax
        self.alpha_min = 1.0 - alpha_max
        self.delta_b = 2.0 / mesh.spacing     # boundary deltaCoeffs 1/(n . (Cf - C))
        self.delta = 1.0 / mesh.spacing       # internal deltaCoeffs
        kind = {"frontAndBack": gk.SYM, "walls": gk.FIXED, "bottom": gk.FIXED, "top": gk.TOP}
        self.kinds = np.array([kind[PATCHES[s]] for s in SIDES], dtype=np.int64)
        # patches whose U is not assignable (constrainHbyA keeps U's value there)
        self.fixes_value = np.array([PATCHES[s] in ("walls", "bottom") for s in SIDES])

    # ---------------------------------------------------------------- initial state
    def initial_state(self, theta: np.ndarray | None = None) -> GasState:
        """The t = 0 fields of the case: U = 0 with the boundary values of 0/U.air (the
        inlet's superficial velocity), p = 0, phi = linearInterpolate(U) & Sf
        (createFields.H 49-60), alpha = max(1 - theta, alphacMin) of the cloud at
        construction (createFields.H 148): empty before manualInjection, so 1."""
        m = self.mesh
        U = np.zeros((3, *m.shape))
        Ub = {s: np.zeros((3, *boundary_cells(U[0], *s).shape)) for s in SIDES}
        Ub[(2, 0)][2] = self.u_in
        phi = [m.area[d] * faces(U[d], d, Ub[(d, 0)][d], Ub[(d, 1)][d]) for d in range(3)]
        theta = np.zeros(m.shape) if theta is None else theta
        alpha = np.maximum(1.0 - theta, self.alpha_min)
        pgrad = {s: np.zeros(boundary_cells(U[0], *s).shape)
                 for s in SIDES if PATCHES[s] in ("walls", "bottom")}
        return GasState(U=U, Ub=Ub, p=np.zeros(m.shape), pgrad=pgrad, phi=phi, alpha=alpha)

    # ---------------------------------------------------------------- boundary conditions
    def update_u_boundaries(self, st: GasState) -> None:
        """U's boundary values as updateCoeffs/evaluate leave them: symmetry the tangential
        part of the cell value (basicSymmetryFvPatchField::evaluate), walls 0 (noSlip),
        bottom inletVelocity/alpha_p (interstitialInletVelocity::updateCoeffs), top
        directionMixed with valueFraction neg(phi)(I - nn), refValue 0
        (pressureInletOutletVelocity::updateCoeffs): outflow zeroGradient, inflow the
        normal component only."""
        U = st.U
        for s in SIDES:
            d, side = s
            name = PATCHES[s]
            inner = boundary_cells(U, d, side)
            if name == "frontAndBack":
                val = inner.copy()
                val[d] = 0.0
            elif name == "walls":
                val = np.zeros_like(inner)
            elif name == "bottom":
                val = np.zeros_like(inner)
                val[2] = self.u_in / boundary_cells(st.alpha, *s)
            else:  # top
                inflow = boundary_face(st.phi[2], 2, 1) < 0.0
                val = inner.copy()
                if inflow.any():
                    val[0][inflow] = 0.0
                    val[1][inflow] = 0.0
            st.Ub[s] = val

    # ---------------------------------------------------------------- the step
    def advance(self, st: GasState, theta: np.ndarray, utrans: np.ndarray,
                ucoeff: np.ndarray) -> None:
        """DPMFoam.C 96-135 once the cloud has evolved: alpha from the particles
        (97-100), the cloud's semi-implicit source (102-118), UcEqn with the momentum
        predictor (UcEqn.H), two pEqn correctors (pEqn.H); docs/refdem-cfd.md has each
        term. ``utrans`` (3, cells) [kg m/s] and ``ucoeff`` (cells) [kg] are the cloud's
        UTrans and UCoeff of this step, ``theta`` its particle volume fraction. The
        momentum matrix is assembled by :func:`.gaskern.assemble_u`."""
        m = self.mesh
        dt, V, A, h = self.dt, m.volume, m.area, m.spacing
        first = st.steps == 0
        # the old times (GeometricField::storeOldTimes before the step's first change)
        alpha_old = st.alpha
        U_old = st.U.copy()
        Ub_old = {s: v.copy() for s, v in st.Ub.items()}
        phi_old = [f.copy() for f in st.phi]
        # DPMFoam.C 97-100: alphac from the particles, alphacf, alphaPhic
        alpha = np.maximum(1.0 - theta, self.alpha_min)
        if first:  # oldTime() created on first use: ddt(alphac) = 0 in a run's first step
            alpha_old = alpha
        st.alpha = alpha
        alphaf = gk.scalar_faces(alpha)
        aphi = (alphaf[0] * st.phi[0], alphaf[1] * st.phi[1], alphaf[2] * st.phi[2])
        # DPMFoam.C 102-118: cloudVolSUSu, the explicit part of KinematicCloud::SU
        su = (utrans + ucoeff * st.U) / (V * dt)
        # the fvMatrix constructor's updateCoeffs: the inlet with the new alpha
        self.update_u_boundaries(st)
        if first:
            Ub_old = {s: v.copy() for s, v in st.Ub.items()}
        bx, by, bz = _pack(st.Ub)
        top_in = boundary_face(st.phi[2], 2, 1) < 0.0
        # UcEqn.H 1-8 (UcEqn.relax(): the case has no relaxation factors)
        G = gk.grad_u(st.U, bx, by, bz, h)
        diag, up, lo, src, bdiag, bsrc, bav = gk.assemble_u(
            st.U, bx, by, bz, self.kinds, top_in, alpha, alpha_old, U_old, *aphi,
            ucoeff, self.nu, dt, self.rho, h, V, A, G)
        # UcEqn.H 12-18: rAUc, rAUcf, phicForces (symmetry: no normal force flux)
        rAU = V / (diag + bav)
        rAUf = gk.scalar_faces(rAU)
        # pEqn.H's matrix depends on these alone: factorised on a worker thread while the
        # momentum predictor runs (the same factor: only the wall time changes)
        gam = [alphaf[d] * rAUf[d] for d in range(3)]
        kp = self._p_matrix(gam)
        q = rAU * su / self.rho
        qf = gk.face_flux_of(q, bx, by, bz, self.kinds, A, _NO_BOUNDARY)
        pf = [qf[d] + rAUf[d] * self.g[d] * A[d] for d in range(3)]
        # UcEqn.H 20-31: the momentum predictor, segregated, with the old p
        r = [pf[d] / rAUf[d] - self._p_sngrad(st, d) * A[d] for d in range(3)]
        rec = gk.reconstruct(r[0], r[1], r[2], A)
        for c in range(3):
            rhs = src[c] + bsrc[c] + V * rec[c]
            gk.sgs_solve(up, lo, diag + bdiag[c], rhs, st.U[c], GS_TOLERANCE, 200)
        self.update_u_boundaries(st)
        # pEqn.H, nCorrectors 2: the same matrix both times, ddtCorr of the old times
        ob = _pack(Ub_old)
        u0f = gk.face_flux_of(U_old, *ob, self.kinds, A, _ALL_BOUNDARY)
        ddtc = [alphaf[d] * rAUf[d] * self._ddt_corr_of(u0f[d], phi_old[d], d)
                for d in range(3)]
        for _ in range(2):
            H = np.empty((3, *m.shape))
            for c in range(3):
                H[c] = ((bav - bdiag[c]) * st.U[c] - gk.offdiag_dot(up, lo, st.U[c])
                        + src[c] + bsrc[c]) / V
            hbya = rAU * H   # pEqn.H 2: constrainHbyA keeps U on noSlip and the inlet
            hf = gk.face_flux_of(hbya, *_pack(st.Ub), self.kinds, A, self.fixes_value)
            phi_hbya = [hf[d] + ddtc[d] + pf[d] for d in range(3)]   # pEqn.H 4-18
            for s in st.pgrad:  # pEqn.H 21, constrainPressure
                d, side = s
                sign = 1.0 if side == 1 else -1.0
                st.pgrad[s] = sign * (boundary_face(phi_hbya[d], d, side) - A[d] * st.Ub[s][d]) \
                    / (A[d] * boundary_cells(rAU, *s))
            # pEqn.H 26-35, then 39 (phic) and 43-45 (Uc)
            st.p = kp.solve(self._p_rhs(st, gam, list(alphaf), phi_hbya, alpha, alpha_old))
            flux = self._p_flux(st, gam)
            st.phi = [phi_hbya[d] - flux[d] / alphaf[d] for d in range(3)]
            rr = [(pf[d] - flux[d] / alphaf[d]) / rAUf[d] for d in range(3)]
            st.U = hbya + rAU * gk.reconstruct(rr[0], rr[1], rr[2], A)
            self.update_u_boundaries(st)
        st.steps += 1

    def _ddt_corr_of(self, u0f: np.ndarray, phi0: np.ndarray, d: int) -> np.ndarray:
        """fvc::ddtCorr(U, phi), Euler (EulerDdtScheme::fvcDdtPhiCorr with ddtScheme's
        fvcDdtPhiCoeff, v1712 form): (1 - min(|phiCorr|/(|phi0| + SMALL), 1)) phiCorr/dt,
        phiCorr = phi0 - Sf . U0_f (``u0f``); zero on patches that fix U's value: noSlip,
        the inlet and the top (directionMixedFvPatchField::fixesValue() is true,
        .H 140-143)."""
        pc = phi0 - u0f
        coeff = 1.0 - np.minimum(np.abs(pc) / (np.abs(phi0) + fv.SMALL), 1.0)
        for side in (0, 1):
            if PATCHES[(d, side)] in FIXES_VALUE:
                fv.set_boundary_face(coeff, d, side, 0.0)
        return coeff * pc / self.dt

    # ---------------------------------------------------------------- pressure
    def _p_sngrad(self, st: GasState, d: int) -> np.ndarray:
        """snGrad(p) on the faces along ``d``, +d oriented (fixedFluxPressure: its stored
        gradient; fixedValue top: (p_b - p_P) deltaCoeffs; symmetry: 0)."""
        p = st.p
        out = np.zeros(self.mesh.face_shape(d))
        fv.inner_faces(out, d)[...] = fv.face_diff(p, d) * self.delta[d]
        for side in (0, 1):
            s = (d, side)
            sign = 1.0 if side == 1 else -1.0
            name = PATCHES[s]
            if s in st.pgrad:
                fv.set_boundary_face(out, d, side, sign * st.pgrad[s])
            elif name == "top":
                fv.set_boundary_face(out, d, side,
                                     (0.0 - boundary_cells(p, *s)) * self.delta_b[d])
        return out

    def _p_matrix(self, gam: list[np.ndarray]) -> BandedSPD:
        """pEqn.H 57-66's matrix: -laplacian(alphacf rAUcf, p), symmetric positive definite
        (the fixedValue top), factorised once for both correctors (the same matrix), on
        :mod:`.linsolve`'s worker thread."""
        m = self.mesh
        A = m.area
        diag = np.zeros(m.shape)
        off = []
        for d in range(3):
            c = fv.inner_faces(gam[d], d) * A[d] * self.delta[d]
            off.append(-c)
            ax = fv.cell_axis(d)
            diag[fv._sl(3, ax, slice(None, -1))] += c
            diag[fv._sl(3, ax, slice(1, None))] += c
            for side in (0, 1):
                if PATCHES[(d, side)] == "top":
                    gb = boundary_face(gam[d], d, side) * A[d]
                    _add_layer(diag[None], (gb * self.delta_b[d])[None], d, side)
        return BandedSPD(self.topo, diag, off, background=True)

    def _p_rhs(self, st: GasState, gam: list[np.ndarray], alphaf: list[np.ndarray],
               phi_hbya: list[np.ndarray], alpha: np.ndarray, alpha_old: np.ndarray
               ) -> np.ndarray:
        """The right-hand side of K p = b: -(ddt(alphac) + div(alphacf phiHbyA)) V plus the
        fixedFluxPressure patches' known fluxes gamma |Sf| snGrad."""
        m = self.mesh
        rhs = (alpha - alpha_old) / self.dt * m.volume + fv.surface_integrate(
            (alphaf[0] * phi_hbya[0], alphaf[1] * phi_hbya[1], alphaf[2] * phi_hbya[2]))
        b = -rhs
        for s in st.pgrad:
            d, side = s
            gb = boundary_face(gam[d], d, side) * m.area[d]
            _add_layer(b[None], (gb * st.pgrad[s])[None], d, side)
        return b

    def _p_flux(self, st: GasState, gam: list[np.ndarray]) -> list[np.ndarray]:
        """pEqn.flux(): gamma |Sf| snGrad(p) on every face, +d oriented."""
        return [gam[d] * self.mesh.area[d] * self._p_sngrad(st, d) for d in range(3)]

    def p_boundary(self, st: GasState, s: tuple[int, int]) -> np.ndarray:
        """p on the patch faces (fixedGradient: p_P + gradient/deltaCoeffs; top 0)."""
        inner = boundary_cells(st.p, *s)
        if s in st.pgrad:
            return inner + st.pgrad[s] / self.delta_b[s[0]]
        if PATCHES[s] == "top":
            return np.zeros_like(inner)
        return inner


#: U's patches whose fixesValue() is true (ddtCorr's coupling coefficient is 0 there)
FIXES_VALUE = ("walls", "bottom", "top")
_NO_BOUNDARY = np.zeros(6, dtype=np.bool_)
_ALL_BOUNDARY = np.ones(6, dtype=np.bool_)


def _pack(ub: dict[tuple[int, int], np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boundary values per direction with the side as the normal axis (:mod:`.gaskern`)."""
    return (np.ascontiguousarray(np.stack([ub[(0, 0)], ub[(0, 1)]], axis=-1)),
            np.ascontiguousarray(np.stack([ub[(1, 0)], ub[(1, 1)]], axis=2)),
            np.ascontiguousarray(np.stack([ub[(2, 0)], ub[(2, 1)]], axis=1)))


def _add_layer(a: np.ndarray, v: np.ndarray, d: int, side: int) -> None:
    """a[:, boundary cell layer (d, side)] += v (a and v with one leading axis)."""
    idx = fv._sl(a.ndim, fv.cell_axis(d, a.ndim), 0 if side == 0 else -1)
    a[idx] += v
