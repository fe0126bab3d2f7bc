"""numba kernels of :mod:`.gas`: the same discretisation, fused into a few loops.

:mod:`.gas` states each term of UcEqn.H and pEqn.H once; these loops evaluate them on
the box (cell arrays ``[iz, iy, ix]``, vector fields ``(3, nz, ny, nx)``, face fields
``(nz, ny, nx+1)`` / ``(nz, ny+1, nx)`` / ``(nz+1, ny, nx)`` oriented along +d, boundary
values packed per direction: ``bx (3, nz, ny, 2)``, ``by (3, nz, 2, nx)``, ``bz (3, 2, ny,
nx)`` with the side as the normal axis). Patch kinds per side: 0 symmetry, 1 fixed value
(noSlip walls, the inlet), 2 the top's pressureInletOutletVelocity.
"""

from __future__ import annotations

import numpy as np

from dpmval.refdem.cfd.jit import njit

SYM, FIXED, TOP = 0, 1, 2
VSMALL = 1e-300
SMALL = 1e-15


@njit(cache=True, inline="always")
def _idx(d, k, i, j):
    """The (z, y, x) array index of position k along d and (i, j) the other two, lower
    first: of a cell in a cell array, or of a face in the face array of direction d.
    d = 0: (iz=j, iy=i, ix=k); d = 1: (iz=j, iy=k, ix=i); d = 2: (iz=k, iy=j, ix=i)."""
    if d == 0:
        return j, i, k
    if d == 1:
        return j, k, i
    return k, j, i


@njit(cache=True, inline="always")
def _bval(bx, by, bz, d, s, i, j, side):
    """Component s of the boundary value on the wall of direction d (side 0: lower, 1:
    upper) at (i, j), the other two positions as in :func:`_idx`: each direction's
    boundary array keeps the side in its own axis."""
    if d == 0:
        return bx[s, j, i, side]
    if d == 1:
        return by[s, j, side, i]
    return bz[s, side, j, i]


@njit(cache=True)
def grad_u(U, bx, by, bz, h):
    """Gauss linear grad(U) at the cells, G[i, j] = d_i U_j (gaussGrad::gradf)."""
    _, nz, ny, nx = U.shape
    G = np.zeros((3, 3, nz, ny, nx))
    for iz in range(nz):
        for iy in range(ny):
            for ix in range(nx):
                for c in range(3):
                    hi = 0.5 * (U[c, iz, iy, ix] + U[c, iz, iy, ix + 1]) if ix < nx - 1 \
                        else bx[c, iz, iy, 1]
                    lo = 0.5 * (U[c, iz, iy, ix - 1] + U[c, iz, iy, ix]) if ix > 0 \
                        else bx[c, iz, iy, 0]
                    G[0, c, iz, iy, ix] = (hi - lo) / h[0]
                    hi = 0.5 * (U[c, iz, iy, ix] + U[c, iz, iy + 1, ix]) if iy < ny - 1 \
                        else by[c, iz, 1, ix]
                    lo = 0.5 * (U[c, iz, iy - 1, ix] + U[c, iz, iy, ix]) if iy > 0 \
                        else by[c, iz, 0, ix]
                    G[1, c, iz, iy, ix] = (hi - lo) / h[1]
                    hi = 0.5 * (U[c, iz, iy, ix] + U[c, iz + 1, iy, ix]) if iz < nz - 1 \
                        else bz[c, 1, iy, ix]
                    lo = 0.5 * (U[c, iz - 1, iy, ix] + U[c, iz, iy, ix]) if iz > 0 \
                        else bz[c, 0, iy, ix]
                    G[2, c, iz, iy, ix] = (hi - lo) / h[2]
    return G


@njit(cache=True)
def assemble_u(U, bx, by, bz, kinds, top_in, alpha, alpha_old, U_old, fx, fy, fz,
               ucoeff, nu, dt, rho, h, vol, area, G):
    """UcEqn.H 1-8 (see :meth:`dpmval.refdem.cfd.gas.GasSolver.advance`): returns diag,
    the face couplings (upper, lower per direction), the source (3, cells), the
    per-component boundary diagonal and source, and the component-averaged boundary
    diagonal. ``fx, fy, fz`` are alphaPhic; ``kinds`` the patch kind per side
    (2 d + side); ``top_in`` marks the top faces with inflow (ny, nx)."""
    _, nz, ny, nx = U.shape
    dims = (nx, ny, nz)
    diag = np.zeros((nz, ny, nx))
    src = np.zeros((3, nz, ny, nx))
    bdiag = np.zeros((3, nz, ny, nx))
    bsrc = np.zeros((3, nz, ny, nx))
    bav = np.zeros((nz, ny, nx))
    upx = np.zeros((nz, ny, nx - 1))
    lox = np.zeros((nz, ny, nx - 1))
    upy = np.zeros((nz, ny - 1, nx))
    loy = np.zeros((nz, ny - 1, nx))
    upz = np.zeros((nz - 1, ny, nx))
    loz = np.zeros((nz - 1, ny, nx))
    third = 2.0 / 3.0
    # ddt, -Sp(ddt alpha + div alphaPhi), the drag's implicit part, cell by cell
    for iz in range(nz):
        for iy in range(ny):
            for ix in range(nx):
                a = alpha[iz, iy, ix]
                div = (fx[iz, iy, ix + 1] - fx[iz, iy, ix] + fy[iz, iy + 1, ix]
                       - fy[iz, iy, ix] + fz[iz + 1, iy, ix] - fz[iz, iy, ix])
                diag[iz, iy, ix] += a * vol / dt
                diag[iz, iy, ix] -= (a - alpha_old[iz, iy, ix]) / dt * vol + div
                diag[iz, iy, ix] += ucoeff[iz, iy, ix] / dt / rho
                for c in range(3):
                    src[c, iz, iy, ix] += alpha_old[iz, iy, ix] * U_old[c, iz, iy, ix] \
                        * vol / dt
    # internal faces: upwind convection with linearUpwindV's correction, -laplacian,
    # and the stress divergence's face values
    for d in range(3):
        n = dims[d]
        na = dims[0] if d != 0 else dims[1]
        nb = dims[2] if d != 2 else dims[1]
        for j in range(nb):
            for i in range(na):
                for k in range(n + 1):
                    # cells on both sides (P low, N high) and the face flux
                    pz = py = px = qz = qy = qx = cz = cy = cx = 0
                    if k > 0:
                        pz, py, px = _idx(d, k - 1, i, j)
                    if k < n:
                        qz, qy, qx = _idx(d, k, i, j)
                    if d == 0:
                        F = fx[j, i, k]
                    elif d == 1:
                        F = fy[j, k, i]
                    else:
                        F = fz[k, j, i]
                    # stress divergence: Sf . X_f, X = alpha nu dev2(T(G)), row d
                    xf0 = 0.0
                    xf1 = 0.0
                    xf2 = 0.0
                    if 0 < k < n:
                        for side in range(2):
                            if side == 0:
                                cz, cy, cx = pz, py, px
                            else:
                                cz, cy, cx = qz, qy, qx
                            g = alpha[cz, cy, cx] * nu
                            tr = G[0, 0, cz, cy, cx] + G[1, 1, cz, cy, cx] + \
                                G[2, 2, cz, cy, cx]
                            x0 = g * (G[0, d, cz, cy, cx] - (third * tr if d == 0 else 0.0))
                            x1 = g * (G[1, d, cz, cy, cx] - (third * tr if d == 1 else 0.0))
                            x2 = g * (G[2, d, cz, cy, cx] - (third * tr if d == 2 else 0.0))
                            xf0 += 0.5 * x0
                            xf1 += 0.5 * x1
                            xf2 += 0.5 * x2
                    else:
                        side = 0 if k == 0 else 1
                        if side == 0:
                            cz, cy, cx = qz, qy, qx
                        else:
                            cz, cy, cx = pz, py, px
                        kind = kinds[2 * d + side]
                        nd = 1.0 if side == 1 else -1.0
                        db = 2.0 / h[d]
                        g = alpha[cz, cy, cx] * nu
                        gb = np.empty((3, 3))
                        for r in range(3):
                            for s in range(3):
                                gb[r, s] = G[r, s, cz, cy, cx]
                        if kind == SYM:
                            for r in range(3):
                                if r != d:
                                    gb[d, r] = 0.0
                                    gb[r, d] = 0.0
                        for s in range(3):
                            ubv = _bval(bx, by, bz, d, s, i, j, side)
                            gb[d, s] = nd * (ubv - U[s, cz, cy, cx]) * db
                        tr = gb[0, 0] + gb[1, 1] + gb[2, 2]
                        xf0 = g * (gb[0, d] - (third * tr if d == 0 else 0.0))
                        xf1 = g * (gb[1, d] - (third * tr if d == 1 else 0.0))
                        xf2 = g * (gb[2, d] - (third * tr if d == 2 else 0.0))
                    xa = area[d]
                    if k > 0:   # the face is P's high face
                        src[0, pz, py, px] += xa * xf0
                        src[1, pz, py, px] += xa * xf1
                        src[2, pz, py, px] += xa * xf2
                    if k < n:   # ... and N's low face
                        src[0, qz, qy, qx] -= xa * xf0
                        src[1, qz, qy, qx] -= xa * xf1
                        src[2, qz, qy, qx] -= xa * xf2
                    if 0 < k < n:
                        w = 1.0 if F >= 0.0 else 0.0
                        lo = -w * F
                        up = lo + F
                        gf = 0.5 * (alpha[pz, py, px] * nu + alpha[qz, qy, qx] * nu)
                        lap = gf * area[d] / h[d]
                        if d == 0:
                            upx[j, i, k - 1] = up - lap
                            lox[j, i, k - 1] = lo - lap
                        elif d == 1:
                            upy[j, k - 1, i] = up - lap
                            loy[j, k - 1, i] = lo - lap
                        else:
                            upz[k - 1, j, i] = up - lap
                            loz[k - 1, j, i] = lo - lap
                        diag[pz, py, px] += -lo + lap
                        diag[qz, qy, qx] += -up + lap
                        # linearUpwindV::correction, limited, times the flux
                        hd = 0.5 * h[d]
                        c0 = 0.0
                        c1 = 0.0
                        c2 = 0.0
                        if F > 0.0:
                            m0 = 0.5 * (U[0, qz, qy, qx] - U[0, pz, py, px])
                            m1 = 0.5 * (U[1, qz, qy, qx] - U[1, pz, py, px])
                            m2 = 0.5 * (U[2, qz, qy, qx] - U[2, pz, py, px])
                            c0 = hd * G[d, 0, pz, py, px]
                            c1 = hd * G[d, 1, pz, py, px]
                            c2 = hd * G[d, 2, pz, py, px]
                        else:
                            m0 = 0.5 * (U[0, pz, py, px] - U[0, qz, qy, qx])
                            m1 = 0.5 * (U[1, pz, py, px] - U[1, qz, qy, qx])
                            m2 = 0.5 * (U[2, pz, py, px] - U[2, qz, qy, qx])
                            c0 = -hd * G[d, 0, qz, qy, qx]
                            c1 = -hd * G[d, 1, qz, qy, qx]
                            c2 = -hd * G[d, 2, qz, qy, qx]
                        cs = c0 * c0 + c1 * c1 + c2 * c2
                        ms = c0 * m0 + c1 * m1 + c2 * m2
                        if cs > 0.0:
                            if ms < 0.0:
                                c0 = c1 = c2 = 0.0
                            elif cs > ms:
                                sc = ms / (cs + VSMALL)
                                c0 *= sc
                                c1 *= sc
                                c2 *= sc
                        src[0, pz, py, px] -= F * c0
                        src[1, pz, py, px] -= F * c1
                        src[2, pz, py, px] -= F * c2
                        src[0, qz, qy, qx] += F * c0
                        src[1, qz, qy, qx] += F * c1
                        src[2, qz, qy, qx] += F * c2
                    else:
                        # boundary coefficients: convection F valueCoeffs, -laplacian
                        side = 0 if k == 0 else 1
                        kind = kinds[2 * d + side]
                        fout = F if side == 1 else -F
                        gbm = alpha[cz, cy, cx] * nu * area[d]
                        db = 2.0 / h[d]
                        avg = 0.0
                        for s in range(3):
                            ubv = _bval(bx, by, bz, d, s, i, j, side)
                            if kind == FIXED:
                                vic = 0.0
                                vbc = ubv
                                gic = -db
                                gbc = db * ubv
                            elif kind == SYM:
                                msk = 1.0 if s == d else 0.0
                                vic = 1.0 - msk
                                vbc = 0.0
                                gic = -db * msk
                                gbc = 0.0
                            else:  # top: directionMixed, inflow fixes the tangential part
                                msk = 1.0 if (top_in[j, i] and s != 2) else 0.0
                                vic = 1.0 - msk
                                vbc = 0.0
                                gic = -db * msk
                                gbc = 0.0
                            ic = fout * vic - gbm * gic
                            bdiag[s, cz, cy, cx] += ic
                            bsrc[s, cz, cy, cx] += -fout * vbc + gbm * gbc
                            avg += ic
                        bav[cz, cy, cx] += avg / 3.0
    return diag, (upx, upy, upz), (lox, loy, loz), src, bdiag, bsrc, bav


@njit(cache=True)
def face_flux_of(v, bx, by, bz, kinds, area, use_boundary):
    """Sf . v_f on every face (linear inside); on the boundary ``Sf . v_b`` where
    ``use_boundary[2 d + side]``, else the extrapolated cell value (0 on symmetry)."""
    _, nz, ny, nx = v.shape
    dims = (nx, ny, nz)
    out = (np.zeros((nz, ny, nx + 1)), np.zeros((nz, ny + 1, nx)), np.zeros((nz + 1, ny, nx)))
    for d in range(3):
        n = dims[d]
        na = dims[0] if d != 0 else dims[1]
        nb = dims[2] if d != 2 else dims[1]
        f = out[d]
        for j in range(nb):
            for i in range(na):
                for k in range(n + 1):
                    a, b, c = _idx(d, k, i, j)
                    if 0 < k < n:
                        pz, py, px = _idx(d, k - 1, i, j)
                        qz, qy, qx = _idx(d, k, i, j)
                        f[a, b, c] = area[d] * (0.5 * (v[d, pz, py, px] + v[d, qz, qy, qx]))
                    else:
                        side = 0 if k == 0 else 1
                        if use_boundary[2 * d + side]:
                            val = _bval(bx, by, bz, d, d, i, j, side)
                        elif kinds[2 * d + side] == SYM:
                            val = 0.0
                        else:
                            cz, cy, cx = _idx(d, 0 if side == 0 else n - 1, i, j)
                            val = v[d, cz, cy, cx]
                        f[a, b, c] = area[d] * val
    return out


@njit(cache=True)
def scalar_faces(a):
    """Linear face values of a cell scalar, the boundary taking the cell's value."""
    nz, ny, nx = a.shape
    fx = np.empty((nz, ny, nx + 1))
    fy = np.empty((nz, ny + 1, nx))
    fz = np.empty((nz + 1, ny, nx))
    for iz in range(nz):
        for iy in range(ny):
            fx[iz, iy, 0] = a[iz, iy, 0]
            fx[iz, iy, nx] = a[iz, iy, nx - 1]
            for ix in range(1, nx):
                fx[iz, iy, ix] = 0.5 * (a[iz, iy, ix - 1] + a[iz, iy, ix])
    for iz in range(nz):
        for ix in range(nx):
            fy[iz, 0, ix] = a[iz, 0, ix]
            fy[iz, ny, ix] = a[iz, ny - 1, ix]
            for iy in range(1, ny):
                fy[iz, iy, ix] = 0.5 * (a[iz, iy - 1, ix] + a[iz, iy, ix])
    for iy in range(ny):
        for ix in range(nx):
            fz[0, iy, ix] = a[0, iy, ix]
            fz[nz, iy, ix] = a[nz - 1, iy, ix]
            for iz in range(1, nz):
                fz[iz, iy, ix] = 0.5 * (a[iz - 1, iy, ix] + a[iz, iy, ix])
    return fx, fy, fz


@njit(cache=True)
def reconstruct(sx, sy, sz, area):
    """fvc::reconstruct: component d = (s_low + s_high)/(2 A_d)."""
    nz, ny, nx = sx.shape[0], sx.shape[1], sx.shape[2] - 1
    out = np.empty((3, nz, ny, nx))
    for iz in range(nz):
        for iy in range(ny):
            for ix in range(nx):
                out[0, iz, iy, ix] = (sx[iz, iy, ix] + sx[iz, iy, ix + 1]) / (2.0 * area[0])
                out[1, iz, iy, ix] = (sy[iz, iy, ix] + sy[iz, iy + 1, ix]) / (2.0 * area[1])
                out[2, iz, iy, ix] = (sz[iz, iy, ix] + sz[iz + 1, iy, ix]) / (2.0 * area[2])
    return out


@njit(cache=True)
def offdiag_dot(up, lo, x):
    """sum_nb a_nb x_nb of the lduMatrix (upper: the owner's row, lower: the neighbour's)."""
    nz, ny, nx = x.shape
    out = np.zeros((nz, ny, nx))
    upx, upy, upz = up
    lox, loy, loz = lo
    for iz in range(nz):
        for iy in range(ny):
            for ix in range(nx - 1):
                out[iz, iy, ix] += upx[iz, iy, ix] * x[iz, iy, ix + 1]
                out[iz, iy, ix + 1] += lox[iz, iy, ix] * x[iz, iy, ix]
    for iz in range(nz):
        for iy in range(ny - 1):
            for ix in range(nx):
                out[iz, iy, ix] += upy[iz, iy, ix] * x[iz, iy + 1, ix]
                out[iz, iy + 1, ix] += loy[iz, iy, ix] * x[iz, iy, ix]
    for iz in range(nz - 1):
        for iy in range(ny):
            for ix in range(nx):
                out[iz, iy, ix] += upz[iz, iy, ix] * x[iz + 1, iy, ix]
                out[iz + 1, iy, ix] += loz[iz, iy, ix] * x[iz, iy, ix]
    return out


@njit(cache=True)
def sgs_solve(up, lo, diag, b, x, tol, max_sweeps):
    """(diag + off) x = b by symmetric Gauss-Seidel sweeps on the box's 7-point stencil
    until |r|_1 <= tol |b|_1 or no progress; returns the sweeps."""
    nz, ny, nx = x.shape
    upx, upy, upz = up
    lox, loy, loz = lo
    bnorm = 0.0
    for iz in range(nz):
        for iy in range(ny):
            for ix in range(nx):
                bnorm += abs(b[iz, iy, ix])
    if bnorm == 0.0:
        bnorm = 1.0
    last = np.inf
    for sweep in range(max_sweeps):
        for direction in range(2):
            for kz in range(nz):
                iz = kz if direction == 0 else nz - 1 - kz
                for ky in range(ny):
                    iy = ky if direction == 0 else ny - 1 - ky
                    for kx in range(nx):
                        ix = kx if direction == 0 else nx - 1 - kx
                        s = b[iz, iy, ix]
                        if ix < nx - 1:
                            s -= upx[iz, iy, ix] * x[iz, iy, ix + 1]
                        if ix > 0:
                            s -= lox[iz, iy, ix - 1] * x[iz, iy, ix - 1]
                        if iy < ny - 1:
                            s -= upy[iz, iy, ix] * x[iz, iy + 1, ix]
                        if iy > 0:
                            s -= loy[iz, iy - 1, ix] * x[iz, iy - 1, ix]
                        if iz < nz - 1:
                            s -= upz[iz, iy, ix] * x[iz + 1, iy, ix]
                        if iz > 0:
                            s -= loz[iz - 1, iy, ix] * x[iz - 1, iy, ix]
                        x[iz, iy, ix] = s / diag[iz, iy, ix]
        r = offdiag_dot(up, lo, x)
        res = 0.0
        for iz in range(nz):
            for iy in range(ny):
                for ix in range(nx):
                    res += abs(b[iz, iy, ix] - diag[iz, iy, ix] * x[iz, iy, ix]
                               - r[iz, iy, ix])
        if res <= tol * bnorm or res >= last:
            return sweep + 1
        last = res
    return max_sweeps
