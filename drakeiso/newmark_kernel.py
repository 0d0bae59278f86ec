"""Compiled steps of the Newmark scheme (drakeiso.newmark): numba functions over flat arrays.

One call advances every copy of a batch by one step h:

    residual  r(a) = M·a + C·v + K·q − τ_b(q, v) − f_ext(t_{n+1})
    q = q_n + h·v_n + h²·[(½ − β)·a_n + β·a],   v = v_n + h·[(1 − γ)·a_n + γ·a]
    Newton    a ← a − J⁻¹·r,   J = M + γh·C + βh²·K + Σ Bᵀ·(βh²·K_t + γh·C_t)·B

per copy, with the elements of drakeiso.bearings.elements at their bearing points.  A point
at plan arm r from the base's centre of mass deforms by d = [x, y] + (R(θ) − I)·r with rate
ḋ = [ẋ − θ̇·r'_y, ẏ + θ̇·r'_x], r' = R(θ)·r; its force f on the base gives the generalized
force [f_x, f_y, r'_x·f_y − r'_y·f_x] and B = [[1, 0, −r'_y], [0, 1, r'_x]] (the tangent
leaves out the change of r' with θ; the residual is exact, so the converged step is too).

EPP and FRICTION elements use the radial return from the step-start plastic displacement p:
with e = d − p, |e| ≤ u_y gives f = k·e, K_t = k·I; |e| > u_y gives f = k·u_y·n,
K_t = k·(u_y/|e|)·(I − n·nᵀ), p' = d − u_y·n (n = e/|e|), dissipating k·u_y·|p' − p|.  The
slip force of FRICTION is evaluated at the step end; its dependence on d and ḋ is left out of
the tangent.
"""
from __future__ import annotations

import numba
import numpy as np

ELASTIC, EPP, FRICTION, VISCOUS = 0, 1, 2, 3


@numba.njit(cache=True)
def _yield(kind, k, uy, F0, kr, rho, vref, dn, vn):
    """Yield displacement (m) of an EPP or FRICTION element at |d| = dn, |ḋ| = vn."""
    if kind == EPP:
        return uy
    Ff = F0 + kr * dn
    if rho != 1.0:
        Ff *= 1.0 - (1.0 - rho) * np.exp(-vn / vref)
    return Ff / k


@numba.njit(cache=True)
def _point(X, Y, TH, XD, YD, THD, rx, ry):
    c, s = np.cos(TH), np.sin(TH)
    rrx, rry = c * rx - s * ry, s * rx + c * ry
    return X + rrx - rx, Y + rry - ry, XD - THD * rry, YD + THD * rrx, rrx, rry


@numba.njit(cache=True)
def _element(j, dx, dy, vx, vy, z, kind, k, uy, F0, kr, rho, vref, cc, zoff):
    """Force the element carries (fx, fy, N), tangents (Kt 2×2 N/m, Ct scalar N·s/m),
    new plastic displacement, slip work (J) and stored energy (J)."""
    kd = kind[j]
    if kd == ELASTIC:
        kk = k[j]
        return kk * dx, kk * dy, kk, 0.0, kk, 0.0, 0.0, 0.0, 0.0, 0.5 * kk * (dx * dx + dy * dy)
    if kd == VISCOUS:
        return cc[j] * vx, cc[j] * vy, 0.0, 0.0, 0.0, 0.0, cc[j], 0.0, 0.0, 0.0
    o = zoff[j]
    px, py = z[o], z[o + 1]
    ex, ey = dx - px, dy - py
    en = np.sqrt(ex * ex + ey * ey)
    u = _yield(kd, k[j], uy[j], F0[j], kr[j], rho[j], vref[j], np.sqrt(dx * dx + dy * dy),
               np.sqrt(vx * vx + vy * vy))
    kk = k[j]
    if en <= u:
        return kk * ex, kk * ey, kk, 0.0, kk, 0.0, 0.0, px, py, 0.5 * kk * en * en
    nx, ny = ex / en, ey / en
    s = kk * u / en
    return (kk * u * nx, kk * u * ny, s * (1.0 - nx * nx), -s * nx * ny, s * (1.0 - ny * ny), 0.0,
            kk * u * (en - u), dx - u * nx, dy - u * ny, 0.5 * kk * u * u)


MAX_HALVINGS = 6
"""A step whose Newton iteration does not converge (the stick–slip states of many sliders
can cycle) is taken again as 2, 4, … 2^MAX_HALVINGS substeps, the external force
interpolated linearly between the step's ends."""


@numba.njit(cache=True)
def _base_state(q, v, ix, iy, it):
    """Base x, y, rz from q and their rates from v; absent DOFs (index −1) are 0."""
    return (q[ix] if ix >= 0 else 0.0, q[iy] if iy >= 0 else 0.0, q[it] if it >= 0 else 0.0,
            v[ix] if ix >= 0 else 0.0, v[iy] if iy >= 0 else 0.0, v[it] if it >= 0 else 0.0)


@numba.njit(cache=True)
def _solve_in_place(A, b, n):
    """b ← A⁻¹·b for the leading n×n block of A (Gaussian elimination with partial pivoting;
    A is overwritten).  A singular pivot leaves b at inf/nan, which fails the Newton test."""
    for col in range(n):
        p = col
        big = abs(A[col, col])
        for i in range(col + 1, n):
            if abs(A[i, col]) > big:
                big, p = abs(A[i, col]), i
        if p != col:
            for jj in range(col, n):
                A[col, jj], A[p, jj] = A[p, jj], A[col, jj]
            b[col], b[p] = b[p], b[col]
        piv = A[col, col]
        if piv == 0.0:
            b[:n] = np.nan
            return
        for i in range(col + 1, n):
            f = A[i, col] / piv
            if f != 0.0:
                for jj in range(col + 1, n):
                    A[i, jj] -= f * A[col, jj]
                b[i] -= f * b[col]
    for i in range(n - 1, -1, -1):
        s_ = b[i]
        for jj in range(i + 1, n):
            s_ -= A[i, jj] * b[jj]
        b[i] = s_ / A[i, i]


@numba.njit(cache=True)
def _copy_step(x, nv, nz, o, n, h, gamma, beta, tol, max_it, Mb_c, K, D, ix, iy, it, e0, e1, bp_of, bp_r,
               kind, k, uy, F0, kr, rho, vref, cc, zoff, fa, fb, zold, ebank, dacc, W, J, Jb):
    """One step h of one copy (DOFs o:o+n of q, v, a; elements e0:e1), in place.  fa, fb (n)
    the external forces at its start and end.  Adds the dissipated energy (J) of each bank
    (element j's bank: ebank[j]) and of the superstructure's damping (last entry) to dacc.
    W (≥ 9, ≥ n), J (≥ n, ≥ n), Jb (3, 3): scratch (no allocation per step).
    Returns (converged, iterations, input work J)."""
    q0, v0, a0, qp, vp, a, q, v, r = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[7], W[8]
    for i in range(n):
        q0[i], v0[i], a0[i] = x[o + i], x[nv + o + i], x[2 * nv + o + i]
        qp[i] = q0[i] + h * v0[i] + h * h * (0.5 - beta) * a0[i]
        vp[i] = v0[i] + h * (1.0 - gamma) * a0[i]
        a[i] = a0[i]
    for j in range(e0, e1):
        if zoff[j] >= 0:
            zold[zoff[j]] = x[3 * nv + zoff[j]]
            zold[zoff[j] + 1] = x[3 * nv + zoff[j] + 1]
    bh2, gh = beta * h * h, gamma * h
    X = Y = TH = XD = YD = THD = 0.0
    converged = False
    itn = 0
    for itn in range(max_it + 1):
        for i in range(n):
            q[i] = qp[i] + bh2 * a[i]
            v[i] = vp[i] + gh * a[i]
        X, Y, TH, XD, YD, THD = _base_state(q, v, ix, iy, it)
        tx, ty, tt = 0.0, 0.0, 0.0
        Jb[:, :] = 0.0
        scale = 0.0
        for j in range(e0, e1):
            b = bp_of[j]
            dx, dy, vx, vy, rrx, rry = _point(X, Y, TH, XD, YD, THD, bp_r[b, 0], bp_r[b, 1])
            fx, fy, kxx, kxy, kyy, ct, w, pxn, pyn, st = _element(j, dx, dy, vx, vy, zold, kind, k, uy, F0,
                                                                kr, rho, vref, cc, zoff)
            tx -= fx
            ty -= fy
            tt -= rrx * fy - rry * fx
            if zoff[j] >= 0:
                x[3 * nv + zoff[j]] = pxn
                x[3 * nv + zoff[j] + 1] = pyn
            sxx, sxy, syy = bh2 * kxx + gh * ct, bh2 * kxy, bh2 * kyy + gh * ct
            # Bᵀ S B with B = [[1, 0, −r'_y], [0, 1, r'_x]]
            bx2 = -sxx * rry + sxy * rrx
            by2 = -sxy * rry + syy * rrx
            Jb[0, 0] += sxx
            Jb[0, 1] += sxy
            Jb[1, 0] += sxy
            Jb[1, 1] += syy
            Jb[0, 2] += bx2
            Jb[2, 0] += bx2
            Jb[1, 2] += by2
            Jb[2, 1] += by2
            Jb[2, 2] += -rry * bx2 + rrx * by2
            scale = max(scale, abs(fx) + abs(fy))
        for i in range(n):
            s_i = -fb[i]
            mi = 0.0
            for jj in range(n):
                mi += Mb_c[i, jj] * a[jj]
                s_i += D[i, jj] * v[jj] + K[i, jj] * q[jj]
            r[i] = s_i + mi
            scale = max(scale, abs(fb[i]), abs(mi))
        if ix >= 0:
            r[ix] -= tx
        if iy >= 0:
            r[iy] -= ty
        if it >= 0:
            r[it] -= tt
        rmax = 0.0
        for i in range(n):
            rmax = max(rmax, abs(r[i]))
        if rmax <= tol * max(scale, 1e-300):
            converged = True
            break
        if itn == max_it:
            break
        for i in range(n):
            for jj in range(n):
                J[i, jj] = Mb_c[i, jj] + gh * D[i, jj] + bh2 * K[i, jj]
        idx = (ix, iy, it)
        for p_ in range(3):
            if idx[p_] < 0:
                continue
            for s_ in range(3):
                if idx[s_] >= 0:
                    J[idx[p_], idx[s_]] += Jb[p_, s_]
        _solve_in_place(J, r, n)
        for i in range(n):
            a[i] -= r[i]
    # energy over the step: slip work, superstructure damping, external work (trapezoid)
    inp = 0.0
    X0, Y0, T0, XD0, YD0, TD0 = _base_state(q0, v0, ix, iy, it)
    for j in range(e0, e1):
        b = bp_of[j]
        if zoff[j] >= 0:
            dx, dy, vx, vy, rrx, rry = _point(X, Y, TH, XD, YD, THD, bp_r[b, 0], bp_r[b, 1])
            u = _yield(kind[j], k[j], uy[j], F0[j], kr[j], rho[j], vref[j], np.sqrt(dx * dx + dy * dy),
                       np.sqrt(vx * vx + vy * vy))
            zo = 3 * nv + zoff[j]
            dacc[ebank[j]] += k[j] * u * np.hypot(x[zo] - zold[zoff[j]], x[zo + 1] - zold[zoff[j] + 1])
        elif kind[j] == VISCOUS:
            dx, dy, vx, vy, _, _ = _point(X, Y, TH, XD, YD, THD, bp_r[b, 0], bp_r[b, 1])
            dx0, dy0, vx0, vy0, _, _ = _point(X0, Y0, T0, XD0, YD0, TD0, bp_r[b, 0], bp_r[b, 1])
            dacc[ebank[j]] += cc[j] * (0.5 * (vx0 + vx) * (dx - dx0) + 0.5 * (vy0 + vy) * (dy - dy0))
    for i in range(n):
        dq = q[i] - q0[i]
        for jj in range(n):
            dacc[dacc.shape[0] - 1] += 0.5 * D[i, jj] * (v0[jj] + v[jj]) * dq
        inp += 0.5 * (fa[i] + fb[i]) * dq
        x[o + i] = q[i]
        x[nv + o + i] = v[i]
        x[2 * nv + o + i] = a[i]
    return converged, itn, inp


@numba.njit(cache=True)
def step(x, nv, nz, h, gamma, beta, tol, max_it, Mb, Kc, cond, lam, table4, base, el_start, bp_of,
         bp_r, kind, k, uy, F0, kr, rho, vref, cc, zoff, ebank, fext0, fext1):
    """Advance the state x = [q, v, a, z, E_bank (B), E_damping, E_in] (nv, nv, nv, nz, B, 1, 1;
    the dissipated energy of each bank and of the superstructure's damping, the input work, J)
    by one step, in
    place.  Mb (C, n, n) per-copy mass blocks; Kc (m, m) the condensed stiffness at the local
    DOFs ``cond`` (C, m) (m = 0: rigid) with [λk, λc] per copy in ``lam``
    (a = λc·λk² if ``table4`` else λc·λk); base (C, 3) local indices of the base's x, y, rz
    (−1 absent); elements el_start[c]:el_start[c+1] belong to copy c, at the bearing points
    bp_of (arms bp_r (nbp, 2) m); fext0, fext1 (nv) the external forces at the step start
    and end (N, N·m).  Returns the number of substeps the worst copy needed (1: none),
    negative if a copy did not converge even at 2^MAX_HALVINGS substeps."""
    C, n = Mb.shape[0], Mb.shape[1]
    m = Kc.shape[0]
    zold = x[3 * nv: 3 * nv + nz].copy()
    worst = 1
    ok = True
    nb_ = x.shape[0] - 3 * nv - nz - 1  # banks + damping
    diss = np.zeros(nb_)
    inp = 0.0
    K = np.zeros((n, n))
    D = np.zeros((n, n))
    fa = np.zeros(n)
    fb = np.zeros(n)
    W = np.empty((9, n))
    Jw = np.empty((n, n))
    Jb = np.empty((3, 3))
    saved_qva = np.empty(3 * n)
    n_el = 0
    for c in range(C):
        n_el = max(n_el, el_start[c + 1] - el_start[c])
    saved_z = np.empty(2 * n_el)
    d_c = np.zeros(nb_)
    for c in range(C):
        o = c * n
        K[:, :] = 0.0
        D[:, :] = 0.0
        if m > 0:
            lk, lc = lam[c, 0], lam[c, 1]
            ad = lc * lk * (lk if table4 else 1.0)
            for i in range(m):
                for jj in range(m):
                    K[cond[c, i], cond[c, jj]] = lk * Kc[i, jj]
                    D[cond[c, i], cond[c, jj]] = ad * Kc[i, jj]
        ix, iy, it = base[c, 0], base[c, 1], base[c, 2]
        e0, e1 = el_start[c], el_start[c + 1]
        # this copy's q, v, a and plastic displacements at the step start (restored before
        # a retry with substeps; the other copies' entries are not touched)
        for i in range(n):
            saved_qva[i], saved_qva[n + i], saved_qva[2 * n + i] = x[o + i], x[nv + o + i], x[2 * nv + o + i]
        for j in range(e0, e1):
            if zoff[j] >= 0:
                saved_z[2 * (j - e0)] = x[3 * nv + zoff[j]]
                saved_z[2 * (j - e0) + 1] = x[3 * nv + zoff[j] + 1]
        n_sub = 1
        for level in range(MAX_HALVINGS + 1):
            n_sub = 2 ** level
            if level > 0:
                for i in range(n):
                    x[o + i], x[nv + o + i], x[2 * nv + o + i] = saved_qva[i], saved_qva[n + i], saved_qva[2 * n + i]
                for j in range(e0, e1):
                    if zoff[j] >= 0:
                        x[3 * nv + zoff[j]] = saved_z[2 * (j - e0)]
                        x[3 * nv + zoff[j] + 1] = saved_z[2 * (j - e0) + 1]
            d_c[:] = 0.0
            i_c, good = 0.0, True
            for s_ in range(n_sub):
                for i in range(n):
                    fa[i] = fext0[o + i] + (fext1[o + i] - fext0[o + i]) * s_ / n_sub
                    fb[i] = fext0[o + i] + (fext1[o + i] - fext0[o + i]) * (s_ + 1) / n_sub
                conv, _, di = _copy_step(x, nv, nz, o, n, h / n_sub, gamma, beta, tol, max_it, Mb[c], K, D,
                                         ix, iy, it, e0, e1, bp_of, bp_r, kind, k, uy, F0, kr, rho, vref,
                                         cc, zoff, fa, fb, zold, ebank, d_c, W, Jw, Jb)
                i_c += di
                if not conv:
                    good = False
                    break
            if good:
                break
        if not good:
            ok = False
        worst = max(worst, n_sub)
        diss += d_c
        inp += i_c
    for b in range(nb_):
        x[3 * nv + nz + b] += diss[b]
    x[x.shape[0] - 1] += inp
    return worst if ok else -worst


@numba.njit(cache=True)
def point_forces(x, nv, base_all, bp_copy, bp_r, bp_of, kind, k, uy, F0, kr, rho, vref, cc, zoff, ebank):
    """Deformation d (nbp, 2, m), force on the base (nbp, 2, N) of every bearing point and the
    stored energy (J) at the state x (the committed plastic displacements); base_all (C, 3)
    the base's x, y, rz indices in q (−1 absent)."""
    n_bp = bp_r.shape[0]
    d = np.zeros((n_bp, 2))
    f = np.zeros((n_bp, 2))
    stored = 0.0
    z = x[3 * nv:]
    for b in range(n_bp):
        c = bp_copy[b]
        X, Y, TH, XD, YD, THD = _base_state(x, x[nv:], base_all[c, 0], base_all[c, 1], base_all[c, 2])
        dx, dy, _, _, _, _ = _point(X, Y, TH, XD, YD, THD, bp_r[b, 0], bp_r[b, 1])
        d[b, 0], d[b, 1] = dx, dy
    for j in range(len(kind)):
        b = bp_of[j]
        c = bp_copy[b]
        X, Y, TH, XD, YD, THD = _base_state(x, x[nv:], base_all[c, 0], base_all[c, 1], base_all[c, 2])
        dx, dy, vx, vy, _, _ = _point(X, Y, TH, XD, YD, THD, bp_r[b, 0], bp_r[b, 1])
        fx, fy, _, _, _, _, _, _, _, st = _element(j, dx, dy, vx, vy, z, kind, k, uy, F0, kr, rho, vref, cc, zoff)
        f[b, 0] -= fx
        f[b, 1] -= fy
        stored += st
    return d, f, stored


@numba.njit(cache=True)
def steps(x, nv, nz, h, gamma, beta, tol, max_it, Mb, Kc, cond, lam, table4, base, el_start, bp_of,
          bp_r, kind, k, uy, F0, kr, rho, vref, cc, zoff, ebank, F):
    """len(F) − 1 consecutive :func:`step` calls; F (n + 1, nv) the external forces at the
    step ends.  Returns (split steps, unconverged steps)."""
    n_split, n_bad = 0, 0
    for s in range(F.shape[0] - 1):
        r = step(x, nv, nz, h, gamma, beta, tol, max_it, Mb, Kc, cond, lam, table4, base, el_start, bp_of,
                 bp_r, kind, k, uy, F0, kr, rho, vref, cc, zoff, ebank, F[s], F[s + 1])
        if r < 0:
            n_bad += 1
        elif r > 1:
            n_split += 1
    return n_split, n_bad
