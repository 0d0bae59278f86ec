"""Compiled steps of the Newmark scheme for FPS buildings (drakeiso.fps_newmark): numba
functions over flat arrays.

One call advances the building by one step h, Newton on the generalized acceleration a:

    r(a) = M(q)·a + c(q, v) − τ_g − G·a_g(t_{n+1}) − τ_s(q, v) − τ_tie(q, v) − Σ_k J_kᵀ·F_k(q, v, p_n)
    q = q_n + h·v_n + h²·[(½ − β)·a_n + β·a],   v = v_n + h·[(1 − γ)·a_n + γ·a]
    a ← a − J⁻¹·r,   J = M + γh·(D + C_t) + βh²·(K + K_t)

with the exact rigid-body terms of every body (M(q) = Σ Jᵀ·diag(m, m, m, R·I·Rᵀ)·J over the
joint chain x, y, z, rz, ry, rx of drakeiso.superstructure, c(q, v) the velocity-product
terms ω × I_w·ω + I_w·J̇·q̇), τ_g gravity, τ_s = −K·q − D·v the condensed superstructure,
τ_tie the vertical tie of the upper floors (drakeiso.bearings.fps_tie) and the bearing
forces F_k (world axes, on the structure) at their application points with Jacobian J_k.

Bearing k (drakeiso.bearings.fps_contact): slider deformation T, Ṫ (dish frame, the exact
pose of drakeiso.bearings.fps_geometry), outward normal n and penetration δ (SDM: n = −e_z,
δ = −T_z; LDM: n = (T − R·e_z)/|T − R·e_z|, δ = |T − R·e_z| − R), N = max(0, k_n·δ + c_n·δ̇),
slider force F_s = −N·n − f (SDM: − (N/R)·[T_x, T_y, 0] besides) with the friction element f
in the tangent plane (projector P_t = I − n·nᵀ): the stick spring k_s and dashpot c_s in
parallel, in series with a rigid–plastic slider of capacity μN whose anchor A sits on the
sliding surface above its plan position p (m; SDM: the plane, LDM: the sphere):

    f = k_s·P_t·(T − A) + c_s·P_t·(Ṫ − Ȧ),   |f| ≤ μN,   ṗ ∥ f,   ṗ = (p − p_n)/h

(the element of the scipy peer, drakeiso.validation.peers; ṗ by backward Euler).  Radial
return from p_n: the trial f* = k_s·P_t·(T − A_n) + c_s·P_t·Ṫ sticks when |f*| ≤ μN, else
f = μN·n_f, n_f = f*/|f*|, p = p_n + n_f,xy·(|f*| − μN)/(k_s + c_s/h) (LDM: the anchor
moves along the tangent and is put back on the sphere through its plan position).
μ(v) = μ_fast − (μ_fast − μ_slow)·exp(−|P_t·Ṫ|/v_ref) at the step end.  The tangent: ∂F_s/∂T
and ∂F_s/∂Ṫ (including ∂f/∂N = μ·n_f, ∂n/∂T and the SDM pendulum term −T_xy·∂(N/R)),
mapped by the exact Jacobian B = ∂T/∂q = ∂Ṫ/∂v; the change of B, Q, P_t and J_k with q is
left out (the residual is exact, so the converged step is too).
"""
from __future__ import annotations

import numba
import numpy as np

# columns of the bearing table (drakeiso.bearings.fps_params.PARAM_NAMES order)
C_R, C_MU, C_MUS, C_VREF, C_KN, C_CN, C_KS, C_SDM, C_UP, C_UREF, C_CS = range(11)
N_E = 7
"""Energy accumulators at the end of the state (J): friction dissipation (slip and stick
dashpot), normal-law dissipation, SDM spring work (stored), tie dissipation (its dashpot and
the work of the overturning couple), superstructure damping, ground input, gravity work."""


@numba.njit(cache=True)
def _mm(A, B):
    """A·B of small matrices (explicit loops: no BLAS call)."""
    n, m, p = A.shape[0], A.shape[1], B.shape[1]
    C = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            a = A[i, k]
            if a != 0.0:
                for j in range(p):
                    C[i, j] += a * B[k, j]
    return C


@numba.njit(cache=True)
def _mv(A, x):
    n, m = A.shape[0], A.shape[1]
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += A[i, k] * x[k]
        y[i] = s
    return y


@numba.njit(cache=True)
def _mtv(A, x):
    """Aᵀ·x."""
    n, m = A.shape[0], A.shape[1]
    y = np.zeros(m)
    for k in range(n):
        for i in range(m):
            y[i] += A[k, i] * x[k]
    return y


@numba.njit(cache=True)
def _rot(rz, ry, rx):
    """R = Rz·Ry·Rx and the joint axes (rows e_z, Rz·e_y, Rz·Ry·e_x), world."""
    ca, sa, cb, sb, cc, sc = np.cos(rz), np.sin(rz), np.cos(ry), np.sin(ry), np.cos(rx), np.sin(rx)
    R = np.empty((3, 3))
    # Rz·Ry = [[ca·cb, −sa, ca·sb], [sa·cb, ca, sa·sb], [−sb, 0, cb]]
    R[0, 0], R[0, 1], R[0, 2] = ca * cb, -sa * cc + ca * sb * sc, sa * sc + ca * sb * cc
    R[1, 0], R[1, 1], R[1, 2] = sa * cb, ca * cc + sa * sb * sc, -ca * sc + sa * sb * cc
    R[2, 0], R[2, 1], R[2, 2] = -sb, cb * sc, cb * cc
    ax = np.empty((3, 3))
    ax[0, 0], ax[0, 1], ax[0, 2] = 0.0, 0.0, 1.0
    ax[1, 0], ax[1, 1], ax[1, 2] = -sa, ca, 0.0
    ax[2, 0], ax[2, 1], ax[2, 2] = ca * cb, sa * cb, -sb
    return R, ax


@numba.njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@numba.njit(cache=True)
def _get6(q, v, idx):
    """q, v of the six chain DOFs x, y, z, rz, ry, rx (index −1: absent, 0)."""
    q6, v6 = np.zeros(6), np.zeros(6)
    for k in range(6):
        if idx[k] >= 0:
            q6[k] = q[idx[k]]
            v6[k] = v[idx[k]]
    return q6, v6


@numba.njit(cache=True)
def mass_bias(q, v, bm, bI, bidx, n):
    """M(q) (n, n) and the velocity-product terms c(q, v) (n) of every body: mass bm (kg),
    body-frame inertia bI (3, 3, kg·m²) about the CM (the body frame's origin), chain
    indices bidx (6) of x, y, z, rz, ry, rx."""
    M = np.zeros((n, n))
    c = np.zeros(n)
    for b in range(bm.shape[0]):
        idx = bidx[b]
        for k in range(3):
            if idx[k] >= 0:
                M[idx[k], idx[k]] += bm[b]
        if idx[3] < 0 and idx[4] < 0 and idx[5] < 0:
            continue
        q6, v6 = _get6(q, v, idx)
        R, ax = _rot(q6[3], q6[4], q6[5])
        Iw = _mm(_mm(R, bI[b]), R.T.copy())
        w = ax[0] * v6[3] + ax[1] * v6[4] + ax[2] * v6[5]
        # J̇·q̇: rates of the joint axes a_y = Rz·e_y (turns with ṙz) and a_x (with ṙz e_z + ṙy a_y)
        w1 = ax[0] * v6[3]
        w2 = w1 + ax[1] * v6[4]
        jd = _cross(w1, ax[1]) * v6[4] + _cross(w2, ax[2]) * v6[5]
        h = _mv(Iw, jd) + _cross(w, _mv(Iw, w))
        for i in range(3):
            ii = idx[3 + i]
            if ii < 0:
                continue
            c[ii] += ax[i, 0] * h[0] + ax[i, 1] * h[1] + ax[i, 2] * h[2]
            for j in range(3):
                jj = idx[3 + j]
                if jj >= 0:
                    Iaj = _mv(Iw, ax[j])
                    M[ii, jj] += ax[i, 0] * Iaj[0] + ax[i, 1] * Iaj[1] + ax[i, 2] * Iaj[2]
    return M, c


@numba.njit(cache=True)
def _point(q6, v6, pb, up, sdm=True):
    """(T, Ṫ dish frame; application arm (world, from the base CM: the bearing point P, or
    the post top S for an upward LDM dish, drakeiso.bearings.fps_contact); Q dish→world with
    the placement sign; joint axes; B (3, 6) = ∂T/∂q = ∂Ṫ/∂v over x, y, z, rz, ry, rx) of a
    bearing at body point pb (m) for the base pose q6, v6."""
    R, ax = _rot(q6[3], q6[4], q6[5])
    w = ax[0] * v6[3] + ax[1] * v6[4] + ax[2] * v6[5]
    t, vt = q6[:3].copy(), v6[:3].copy()
    arm = _mv(R, pb)
    B = np.zeros((3, 6))
    Q = np.zeros((3, 3))
    if up:
        rS = pb - t
        vS = vt + _cross(w, rS)
        Tw = pb - (t + arm)
        T = _mtv(R, Tw)
        Td = -_mtv(R, vS)
        T[1], T[2], Td[1], Td[2] = -T[1], -T[2], -Td[1], -Td[2]
        for i in range(3):
            sg = -1.0 if i == 0 else 1.0  # −F (the reaction of the slider force)
            for j in range(3):
                Q[j, i] = sg * R[j, i]
                B[i, j] = sg * R[j, i]    # Ṫ = −F·Rᵀ·(ṫ + ω × rS)
        for k in range(3):
            c = _cross(ax[k], rS)
            for i in range(3):
                B[i, 3 + k] = B[i, 0] * c[0] + B[i, 1] * c[1] + B[i, 2] * c[2]
        if not sdm:
            arm = rS
    else:
        T = t + arm - pb
        Td = vt + _cross(w, arm)
        for i in range(3):
            Q[i, i] = 1.0
            B[i, i] = 1.0
        for k in range(3):
            c = _cross(ax[k], arm)
            for i in range(3):
                B[i, 3 + k] = c[i]
    return T, Td, arm, Q, ax, B


@numba.njit(cache=True)
def _contact(T, Td, par, p, pd):
    """Contact geometry of one bearing (drakeiso.bearings.fps_contact): outward normal n,
    δ (m), δ̇ (m/s), ∂n/∂T (3, 3), the tangential projector I − n·nᵀ, and the friction
    element's anchor (3, dish frame, m) and its rate from the slip state p, ṗ (plan, m, m/s).
    SDM: n = −e_z, δ = −T_z, anchor [p, T_z].  LDM: n = (T − R·e_z)/|T − R·e_z|,
    δ = |T − R·e_z| − R, anchor on the sphere below p: z = R − sqrt(R² − |p|²)."""
    R = par[C_R]
    n = np.zeros(3)
    dn = np.zeros((3, 3))
    Pt = np.zeros((3, 3))
    A, Ad = np.zeros(3), np.zeros(3)
    A[0], A[1], Ad[0], Ad[1] = p[0], p[1], pd[0], pd[1]
    if par[C_SDM] > 0.5:
        n[2] = -1.0
        delta, ddelta = -T[2], -Td[2]
        Pt[0, 0] = Pt[1, 1] = 1.0
        A[2] = T[2]
    else:
        D0, D1, D2 = T[0], T[1], T[2] - R
        dist = np.sqrt(D0 * D0 + D1 * D1 + D2 * D2)
        n[0], n[1], n[2] = D0 / dist, D1 / dist, D2 / dist
        delta = dist - R
        ddelta = n[0] * Td[0] + n[1] * Td[1] + n[2] * Td[2]
        for i in range(3):
            for j in range(3):
                Pt[i, j] = (1.0 if i == j else 0.0) - n[i] * n[j]
                dn[i, j] = Pt[i, j] / dist
        rr = max(R * R - p[0] * p[0] - p[1] * p[1], 1e-300)
        A[2] = R - np.sqrt(rr)
        Ad[2] = (p[0] * pd[0] + p[1] * pd[1]) / np.sqrt(rr)
    return n, delta, ddelta, dn, Pt, A, Ad


@numba.njit(cache=True)
def bearing(q6, v6, pb, par, p, pd, h, on_step):
    """One FPS bearing (SDM or LDM): (force on the structure Fw (3, world, N), generalized
    force (6: x, y, z, rz, ry, rx), tangents dτ/dq (6, 6) and dτ/dv (6, 6) of −τ, new slip p,
    ṗ, N, T, Ṫ, slip work μN·|Δ anchor| (J), friction element force (3, dish frame, N)).
    ``on_step``: the radial return of a step h from p (else the state as it is:
    f = k_s·P_t·(T − anchor) + c_s·P_t·(Ṫ − anchor rate))."""
    R, kn, cn, ks, cs = par[C_R], par[C_KN], par[C_CN], par[C_KS], par[C_CS]
    up, sdm = par[C_UP] > 0.5, par[C_SDM] > 0.5
    T, Td, arm, Q, ax, B = _point(q6, v6, pb, up, sdm)
    n, delta, ddelta, dn, Pt, A, Ad = _contact(T, Td, par, p, pd)
    Ntr = kn * delta + cn * ddelta
    N = Ntr if Ntr > 0.0 else 0.0
    dNdT = np.zeros(3)
    dNdTd = np.zeros(3)
    if Ntr > 0.0:
        for j in range(3):
            dNdT[j], dNdTd[j] = kn * n[j], cn * n[j]
    speed = 0.0
    for i in range(3):
        u = Pt[i, 0] * Td[0] + Pt[i, 1] * Td[1] + Pt[i, 2] * Td[2]
        speed += u * u
    speed = np.sqrt(speed)
    muf, mus = par[C_MU], par[C_MUS]
    mu = muf - (muf - mus) * np.exp(-speed / par[C_VREF]) if muf != mus else muf
    rough = muf > 0.0 or mus > 0.0
    cap = mu * N
    f = np.zeros(3)
    dfdT = np.zeros((3, 3))
    dfdTd = np.zeros((3, 3))
    pn, pdn = p.copy(), pd.copy()
    slip_work = 0.0
    if rough:
        if on_step:
            fs = ks * _mv(Pt, T - A) + cs * _mv(Pt, Td)
            fn = np.sqrt(fs[0] ** 2 + fs[1] ** 2 + fs[2] ** 2)
            if fn <= cap:
                f[:] = fs
                pdn[:] = 0.0
                for i in range(3):
                    for j in range(3):
                        dfdT[i, j] = ks * Pt[i, j]
                        dfdTd[i, j] = cs * Pt[i, j]
            else:
                nf = fs / fn
                lam = (fn - cap) / (ks + cs / h)
                pn[0], pn[1] = p[0] + lam * nf[0], p[1] + lam * nf[1]
                pdn[0], pdn[1] = lam * nf[0] / h, lam * nf[1] / h
                f[:] = cap * nf
                sc = cap / fn
                for i in range(3):
                    for j in range(3):
                        Pm = sc * (Pt[i, j] - nf[i] * nf[j])
                        dfdT[i, j] = Pm * ks + mu * nf[i] * dNdT[j]
                        dfdTd[i, j] = Pm * cs + mu * nf[i] * dNdTd[j]
                slip_work = cap * lam
        else:
            f[:] = ks * _mv(Pt, T - A) + cs * _mv(Pt, Td - Ad)
    Fs = -N * n - f
    dFdT = np.zeros((3, 3))
    dFdTd = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            dFdT[i, j] = -n[i] * dNdT[j] - N * dn[i, j] - dfdT[i, j]
            dFdTd[i, j] = -n[i] * dNdTd[j] - dfdTd[i, j]
    if sdm:
        for i in range(2):
            Fs[i] -= N / R * T[i]
            for j in range(3):
                dFdT[i, j] -= T[i] / R * dNdT[j]
                dFdTd[i, j] -= T[i] / R * dNdTd[j]
            dFdT[i, i] -= N / R
    Fw = _mv(Q, Fs)
    # Jc (3, 6): Jacobian of the application point's velocity
    Jc = np.zeros((3, 6))
    for k in range(3):
        Jc[k, k] = 1.0
        Jc[:, 3 + k] = _cross(ax[k], arm)
    gen = _mtv(Jc, Fw)
    JQ = _mm(Jc.T.copy(), Q)
    KT = -_mm(JQ, _mm(dFdT, B))
    CT = -_mm(JQ, _mm(dFdTd, B))
    return Fw, gen, KT, CT, pn, pdn, N, T, Td, slip_work, f


@numba.njit(cache=True)
def _tie(q, v, ti, tf):
    """Tie of upper floor (drakeiso.bearings.fps_tie): (Δ m, Δ̇ m/s, J (8) over the indices
    ti = [zj, zb, ry, rx, xj, xb, yj, yb], k·Δ + c·Δ̇ N)."""
    def Q(i):
        return q[i] if i >= 0 else 0.0
    dx = tf[0] + Q(ti[4]) - Q(ti[5])
    dy = tf[1] + Q(ti[6]) - Q(ti[7])
    ry, rx = Q(ti[2]), Q(ti[3])
    J = np.array([1.0, -1.0, dx, -dy, ry, -ry, -rx, rx])
    delta = Q(ti[0]) - (Q(ti[1]) - ry * dx + rx * dy)
    dd = 0.0
    for m in range(8):
        if ti[m] >= 0:
            dd += J[m] * v[ti[m]]
    return delta, dd, J, tf[3] * delta + tf[4] * dd


@numba.njit(cache=True)
def forces(q, v, z, h, on_step, bm, bI, bidx, gvec, K, D, bq, bpb, bpar, ti, tf, fext, bh2, gh, Jm):
    """Generalized force f (n) on the structure besides the inertia (gravity, ground, bearings,
    superstructure, ties), the mass matrix and velocity-product terms, the new bearing states
    (2 slip + 2 rate per bearing), and (when bh2 > 0) the Newton Jacobian into Jm; plus
    per-bearing N (N), and the powers/works the energy booking needs."""
    n = q.shape[0]
    M, c = mass_bias(q, v, bm, bI, bidx, n)
    f = gvec + fext
    zn = z.copy()
    nb = bq.shape[0]
    Nb = np.zeros(nb)
    slip = 0.0
    fs = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += K[i, j] * q[j] + D[i, j] * v[j]
        fs[i] = -s
        f[i] += fs[i]
    if bh2 > 0.0:
        for i in range(n):
            for j in range(n):
                Jm[i, j] = M[i, j] + gh * D[i, j] + bh2 * K[i, j]
    for k in range(nb):
        q6, v6 = _get6(q, v, bq[k])
        Fw, gen, KT, CT, pn, pdn, N, T, Td, sw, fe = bearing(q6, v6, bpb[k], bpar[k], z[4 * k:4 * k + 2],
                                                             z[4 * k + 2:4 * k + 4], h, on_step)
        zn[4 * k], zn[4 * k + 1], zn[4 * k + 2], zn[4 * k + 3] = pn[0], pn[1], pdn[0], pdn[1]
        Nb[k] = N
        slip += sw
        for a_ in range(6):
            ia = bq[k, a_]
            if ia < 0:
                continue
            f[ia] += gen[a_]
            if bh2 > 0.0:
                for b_ in range(6):
                    ib = bq[k, b_]
                    if ib >= 0:
                        Jm[ia, ib] += bh2 * KT[a_, b_] + gh * CT[a_, b_]
    for r in range(ti.shape[0]):
        delta, dd, J, F = _tie(q, v, ti[r], tf[r])
        for m in range(8):
            if ti[r, m] >= 0:
                f[ti[r, m]] -= F * J[m]
        hj = tf[r, 2]
        iry, irx, ixj, iyj = ti[r, 2], ti[r, 3], ti[r, 4], ti[r, 6]
        if iry >= 0 and ixj >= 0:
            f[iry] -= hj * fs[ixj]
        if irx >= 0 and iyj >= 0:
            f[irx] += hj * fs[iyj]
        if bh2 > 0.0:
            kc = bh2 * tf[r, 3] + gh * tf[r, 4]
            for m in range(8):
                if ti[r, m] < 0:
                    continue
                for m2 in range(8):
                    if ti[r, m2] >= 0:
                        Jm[ti[r, m], ti[r, m2]] += kc * J[m] * J[m2]
            for j in range(n):
                if iry >= 0 and ixj >= 0:
                    Jm[iry, j] -= hj * (bh2 * K[ixj, j] + gh * D[ixj, j])
                if irx >= 0 and iyj >= 0:
                    Jm[irx, j] += hj * (bh2 * K[iyj, j] + gh * D[iyj, j])
    return f, M, c, zn, Nb, slip, fs


@numba.njit(cache=True)
def powers(q, v, z, bq, bpb, bpar, ti, tf, fs, D):
    """Dissipated powers (W) at a state: friction (stick dashpot c_s·|Ṫ_xy − ṗ|², the slip
    itself is booked as μN·|Δp|), normal law N·δ̇ − k_n·δ⁺·δ̇, tie c·Δ̇² − M·ṙ (its
    overturning couple), superstructure damping vᵀ·D·v; the SDM spring power (N/R)·T·Ṫ; and
    the stored energy (J) of the normal law, stick springs and ties."""
    pf = pn = pt = psdm = stored = 0.0
    for k in range(bq.shape[0]):
        q6, v6 = _get6(q, v, bq[k])
        par = bpar[k]
        T, Td, _, _, _, _ = _point(q6, v6, bpb[k], par[C_UP] > 0.5, par[C_SDM] > 0.5)
        n, delta, ddelta, _, Pt, A, Ad = _contact(T, Td, par, z[4 * k:4 * k + 2], z[4 * k + 2:4 * k + 4])
        N = max(par[C_KN] * delta + par[C_CN] * ddelta, 0.0)
        dpos = max(delta, 0.0)
        pn += N * ddelta - par[C_KN] * dpos * ddelta
        stored += 0.5 * par[C_KN] * dpos * dpos
        if par[C_SDM] > 0.5:
            psdm += N / par[C_R] * (T[0] * Td[0] + T[1] * Td[1])
        if par[C_MU] > 0.0 or par[C_MUS] > 0.0:
            e = _mv(Pt, T - A)
            u = _mv(Pt, Td - Ad)
            pf += par[C_CS] * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
            stored += 0.5 * par[C_KS] * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    for r in range(ti.shape[0]):
        delta, dd, J, F = _tie(q, v, ti[r], tf[r])
        pt += tf[r, 4] * dd * dd
        stored += 0.5 * tf[r, 3] * delta * delta
        iry, irx, ixj, iyj = ti[r, 2], ti[r, 3], ti[r, 4], ti[r, 6]
        if iry >= 0 and ixj >= 0:
            pt -= -tf[r, 2] * fs[ixj] * v[iry]
        if irx >= 0 and iyj >= 0:
            pt -= tf[r, 2] * fs[iyj] * v[irx]
    Dv = _mv(D, v)
    pd = 0.0
    for i in range(v.shape[0]):
        pd += v[i] * Dv[i]
    return pf, pn, pt, pd, psdm, stored


MAX_HALVINGS = 6
"""A step whose Newton iteration does not converge is taken again as 2, 4, … 2^MAX_HALVINGS
substeps, the external force interpolated linearly between the step's ends."""


@numba.njit(cache=True)
def _substep(x, n, nz, h, gamma, beta, tol, max_it, bm, bI, bidx, gvec, K, D, bq, bpb, bpar, ti, tf,
             fa, fb):
    """One step h in place; returns (converged, iterations)."""
    q0, v0, a0 = x[:n].copy(), x[n:2 * n].copy(), x[2 * n:3 * n].copy()
    z0 = x[3 * n:3 * n + nz].copy()
    qp = q0 + h * v0 + h * h * (0.5 - beta) * a0
    vp = v0 + h * (1.0 - gamma) * a0
    a = a0.copy()
    bh2, gh = beta * h * h, gamma * h
    Jm = np.zeros((n, n))
    converged = False
    itn = 0
    q, v = qp + bh2 * a, vp + gh * a
    zn = z0
    slip = 0.0
    for itn in range(max_it + 1):
        q, v = qp + bh2 * a, vp + gh * a
        f, M, c, zn, Nb, slip, fs = forces(q, v, z0, h, True, bm, bI, bidx, gvec, K, D, bq, bpb, bpar, ti, tf,
                                           fb, bh2, gh, Jm)
        Ma = _mv(M, a)
        r = Ma + c - f
        scale = 0.0
        for i in range(n):
            scale = max(scale, abs(Ma[i]), abs(f[i] - gvec[i]), abs(gvec[i]))
        rmax = 0.0
        for i in range(n):
            rmax = max(rmax, abs(r[i]))
        if rmax <= tol * max(scale, 1e-300):
            converged = True
            break
        if itn == max_it:
            break
        a = a - np.linalg.solve(Jm, r)
    # energy: powers by the trapezoid, the slip work μN·|Δp|, external work on Δq
    E = 3 * n + nz
    fs0 = -(_mv(K, q0) + _mv(D, v0))
    pf0, pn0, pt0, pd0, ps0, _ = powers(q0, v0, z0, bq, bpb, bpar, ti, tf, fs0, D)
    fs1 = -(_mv(K, q) + _mv(D, v))
    pf1, pn1, pt1, pd1, ps1, _ = powers(q, v, zn, bq, bpb, bpar, ti, tf, fs1, D)
    x[E] += 0.5 * h * (pf0 + pf1) + slip
    x[E + 1] += 0.5 * h * (pn0 + pn1)
    x[E + 2] += 0.5 * h * (ps0 + ps1)
    x[E + 3] += 0.5 * h * (pt0 + pt1)
    x[E + 4] += 0.5 * h * (pd0 + pd1)
    dq = q - q0
    x[E + 5] += 0.5 * ((fa + fb) @ dq)
    x[E + 6] += gvec @ dq
    x[:n] = q
    x[n:2 * n] = v
    x[2 * n:3 * n] = a
    x[3 * n:3 * n + nz] = zn
    return converged, itn


@numba.njit(cache=True)
def steps(x, n, nz, h, gamma, beta, tol, max_it, bm, bI, bidx, gvec, K, D, bq, bpb, bpar, ti, tf, F):
    """len(F) − 1 consecutive steps h of the state x = [q, v, a (n each), bearing states
    (nz = 4 per bearing: p m, ṗ m/s), N_E energy accumulators (J)] in place; F (m + 1, n) the
    external forces G·a_g (+ applied) at the step ends (N, N·m).  Returns (split steps,
    unconverged steps)."""
    n_split, n_bad = 0, 0
    for s in range(F.shape[0] - 1):
        saved = x.copy()
        good = False
        n_sub = 1
        for level in range(MAX_HALVINGS + 1):
            n_sub = 2 ** level
            if level > 0:
                x[:] = saved
            good = True
            for j in range(n_sub):
                fa = F[s] + (F[s + 1] - F[s]) * (j / n_sub)
                fb = F[s] + (F[s + 1] - F[s]) * ((j + 1) / n_sub)
                conv, _ = _substep(x, n, nz, h / n_sub, gamma, beta, tol, max_it, bm, bI, bidx, gvec, K, D,
                                   bq, bpb, bpar, ti, tf, fa, fb)
                if not conv:
                    good = False
                    break
            if good:
                break
        if not good:
            n_bad += 1
        elif n_sub > 1:
            n_split += 1
    return n_split, n_bad
