"""The study's method, compiled: iterative overlap estimation around point-to-point ICP in Numba.

The same algorithm as :func:`roversim.mapping.registration.overlap_icp.overlap_icp` with
``inner="point_to_point"`` and no weights (Hasegawa & Kunii 2006; Besl & McKay 1992), step for
step: the full maps registered first, then rounds that delete each map's points without a
counterpart within the round's threshold and register the rest, the last threshold repeated
until the kept sets and the pose stop changing. Every nearest neighbour is exact, so the pairs
are the NumPy loop's: the compiled k-d tree of :mod:`roversim.mapping.registration.kdtree`
(the trimmed target a mask on the full map's tree) is searched only when needed - each source
point remembers its ``CANDIDATES`` nearest target points and how far every other one was at
its last search, and while the nearest candidate stays nearer than that distance less how far
the point has moved since (the triangle inequality), it is the nearest neighbour; the same
memory answers most overlap tests (a candidate within the threshold, or every other point
surely beyond it). Only the order of the floating-point sums differs (sequential here, BLAS
there), which moves a pose by about 1e-15 relative - and, rarely, enough to flip a near-tied
neighbour and end a few iterations apart (``docs/benchmarks.md`` gives the measured agreement).
Remembering candidates between searches of an ICP is the idea of cached k-d tree search
(Nuchter, Lingemann & Hertzberg 2007, "Cached k-d tree search for ICP algorithms"), made exact
here by the distance bound.

Why: the study's method on a thousand-point map makes about a hundred k-d tree passes, and the
Python and NumPy calls around each pass cost as much as the pass; a Monte Carlo study of
thousands of registrations (the study's Table 1) spends most of its time here.
Degrees of freedom ``2d`` and ``3d`` (x, y, z and yaw); ``6dof`` stays with the NumPy loop.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
from numba import njit, prange

from roversim.mapping.registration import kdtree as kd
from roversim.mapping.registration.kdtree import KdTree

MIN_PAIRS = 6  # icp.MIN_PAIRS: fewer points than this and a registration does not run
MIN_KEPT = 10  # overlap_icp: a round keeping fewer points on either side ends the estimation
SLACK_M = 1e-9  # rounding allowance of the remembered-candidates test (m)
CANDIDATES = 4  # nearest points remembered per source point between searches
PARALLEL_MIN = 4000  # fewer rows than this pair on one thread (a parallel launch costs more)
DOF_CODES = {"2d": 0, "3d": 1}

# Numba picks its threading layer once per process, at the first parallel call: unless the user
# chose one, OpenMP and Numba's own work queue before TBB, whose probe warns when an older TBB
# (such as one bundled by another wheel) is on the path
if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]


@njit(cache=True)
def _rigid_mul(Ra: np.ndarray, ta: np.ndarray, Rb: np.ndarray, tb: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(Ra, ta) after (Rb, tb): the rotation and translation of ``A @ B``."""
    R = np.zeros((3, 3))
    t = np.zeros(3)
    for i in range(3):
        for j in range(3):
            R[i, j] = Ra[i, 0] * Rb[0, j] + Ra[i, 1] * Rb[1, j] + Ra[i, 2] * Rb[2, j]
        t[i] = Ra[i, 0] * tb[0] + Ra[i, 1] * tb[1] + Ra[i, 2] * tb[2] + ta[i]
    return R, t


@njit(cache=True)
def _corners(pts: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The 8 corners of the box around ``pts[rows]``, in ``icp.bbox_corners``' order."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for k in rows:
        for d in range(3):
            lo[d] = min(lo[d], pts[k, d])
            hi[d] = max(hi[d], pts[k, d])
    c = np.empty((8, 3))
    n = 0
    for a in (lo[0], hi[0]):
        for b in (lo[1], hi[1]):
            for z in (lo[2], hi[2]):
                c[n, 0], c[n, 1], c[n, 2] = a, b, z
                n += 1
    return c


@njit(cache=True)
def _increment(R: np.ndarray, t: np.ndarray, dR: np.ndarray, dt: np.ndarray,
               corners: np.ndarray) -> float:
    """How far the increment (dR, dt) moves the corners carried by (R, t): ``icp.increment_size``."""
    best = 0.0
    for k in range(8):
        m = np.empty(3)
        for i in range(3):
            m[i] = (corners[k, 0] * R[i, 0] + corners[k, 1] * R[i, 1] + corners[k, 2] * R[i, 2]
                    + t[i])
        s = 0.0
        for i in range(3):
            v = dR[i, 0] * m[0] + dR[i, 1] * m[1] + dR[i, 2] * m[2] + dt[i] - m[i]
            s += v * v
        best = max(best, s)
    return math.sqrt(best)


@njit(cache=True)
def _best_active(pts: np.ndarray, cand: np.ndarray, n: int, active: np.ndarray, masked: bool,
                 px: float, py: float, pz: float) -> tuple[int, float]:
    """The nearest active point among ``cand[:n]`` and its squared distance (-1, inf: none)."""
    b, e2 = -1, np.inf
    for c in range(n):
        i = cand[c]
        if masked and not active[i]:
            continue
        dx, dy, dz = pts[i, 0] - px, pts[i, 1] - py, pts[i, 2] - pz
        d2 = dx * dx + dy * dy + dz * dz
        if d2 < e2:
            b, e2 = i, d2
    return b, e2


@njit(cache=True)
def _pair_rows(lo: int, hi: int, source: np.ndarray, rows: np.ndarray, R: np.ndarray,
               t: np.ndarray, tree: KdTree, active: np.ndarray, counts: np.ndarray,
               masked: bool, mem: tuple, round_: int, step: float, p: np.ndarray,
               x: np.ndarray, stack: np.ndarray, stack_d2: np.ndarray, out_i: np.ndarray,
               out_d2: np.ndarray) -> None:
    """One ICP iteration's pairs for ``rows[lo:hi]``: ``p[j]`` the source point ``rows[j]``
    at (R, t), ``x[j]`` its nearest active target point (see :func:`_icp` for the memory).
    Each row touches only its own point's memory, so disjoint ranges can run at once."""
    cand, n_cand, reach, at, spread, _, of_round = mem
    pts = tree.points
    for j in range(lo, hi):
        s = rows[j]
        for i in range(3):
            p[j, i] = (source[s, 0] * R[i, 0] + source[s, 1] * R[i, 1]
                       + source[s, 2] * R[i, 2] + t[i])
        px, py, pz = p[j, 0], p[j, 1], p[j, 2]
        valid = of_round[s] == -1 or of_round[s] == round_
        b, e2 = -1, np.inf
        if valid:
            b, e2 = _best_active(pts, cand[s], n_cand[s], active, masked, px, py, pz)
        ok = False
        if b >= 0:
            dx, dy, dz = px - at[s, 0], py - at[s, 1], pz - at[s, 2]
            ok = math.sqrt(e2) + SLACK_M < reach[s] - math.sqrt(dx * dx + dy * dy + dz * dz)
        if not ok and 2.0 * step < spread[s]:  # the candidates would last: renew them
            n = kd.nearest_k(tree, px, py, pz, active, counts, masked, stack, stack_d2,
                             out_i, out_d2)
            n_cand[s] = n
            cand[s, :n] = out_i[:n]
            of_round[s] = round_ if masked else -1
            if n == CANDIDATES:
                reach[s] = math.sqrt(out_d2[n - 1])
                spread[s] = reach[s] - math.sqrt(out_d2[0])
            else:
                reach[s] = spread[s] = np.inf
            at[s, 0], at[s, 1], at[s, 2] = px, py, pz
            b, e2 = _best_active(pts, cand[s], n, active, masked, px, py, pz)
            ok = b >= 0 and math.sqrt(e2) + SLACK_M < reach[s]
        elif not ok:  # moving fast: try the candidates again a little later
            spread[s] *= 2.0
        if not ok:  # the nearest active point, bounded by the best candidate
            b, e2 = kd.nearest_one(tree, px, py, pz, b, e2, active, counts, masked,
                                   stack, stack_d2)
        x[j, 0], x[j, 1], x[j, 2] = pts[b, 0], pts[b, 1], pts[b, 2]


@njit(cache=True, parallel=True)
def _pair_chunks(chunks: int, source: np.ndarray, rows: np.ndarray, R: np.ndarray,
                 t: np.ndarray, tree: KdTree, active: np.ndarray, counts: np.ndarray,
                 masked: bool, mem: tuple, round_: int, step: float, p: np.ndarray,
                 x: np.ndarray) -> None:
    """:func:`_pair_rows` over all rows in ``chunks`` contiguous ranges on Numba's threads,
    each with its own search scratch: the same pairs as one range (every search is exact and
    reads only its own point's memory)."""
    k = rows.shape[0]
    for c in prange(chunks):
        _pair_rows(c * k // chunks, (c + 1) * k // chunks, source, rows, R, t, tree, active,
                   counts, masked, mem, round_, step, p, x, np.empty(kd.STACK, np.int64),
                   np.empty(kd.STACK), np.empty(CANDIDATES, np.int64), np.empty(CANDIDATES))


@njit(cache=True)
def _icp(source: np.ndarray, rows: np.ndarray, tree: KdTree, active: np.ndarray,
         counts: np.ndarray, masked: bool, n_target: int, R: np.ndarray, t: np.ndarray,
         dof: int, max_iterations: int, tol_m: float, mem: tuple, all_corners: np.ndarray,
         round_: int, stack: np.ndarray, stack_d2: np.ndarray, chunks: int
         ) -> tuple[np.ndarray, np.ndarray, int]:
    """Point-to-point ICP of ``source[rows]`` to the (active) tree points from (R, t):
    ``icp.iterate`` with no distance cap. Returns the pose and the iterations run.

    ``mem`` (see :func:`_memory`) remembers, per source point, its ``CANDIDATES`` nearest
    target points at its last search and how far every other one was then (``reach``): of the
    whole target (``of_round`` -1, valid in every round) or of the round ``round_``'s active
    points (valid in that round alone), and where the point was then (``at``). By the
    triangle inequality no other point can have come nearer than ``reach`` less the distance
    the point has moved since, so the nearest active candidate is the nearest active point
    while it is nearer than that; only otherwise does a point search the tree again.
    ``last_step[0]``: the last iteration's largest motion (``all_corners``: the whole source's
    box), which says whether renewed candidates would last."""
    last_step = mem[5]
    k = rows.shape[0]
    if k < MIN_PAIRS or n_target < MIN_PAIRS:
        return R, t, 0
    corners = _corners(source, rows)
    out_i = np.empty(CANDIDATES, np.int64)
    out_d2 = np.empty(CANDIDATES)
    p = np.empty((k, 3))
    x = np.empty((k, 3))
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 -- `it` is returned (iterations run)
        if chunks > 1 and k >= PARALLEL_MIN:
            _pair_chunks(chunks, source, rows, R, t, tree, active, counts, masked, mem, round_,
                         last_step[0], p, x)
        else:
            _pair_rows(0, k, source, rows, R, t, tree, active, counts, masked, mem, round_,
                       last_step[0], p, x, stack, stack_d2, out_i, out_d2)
        # best_fit_transform (uniform weights, yaw only): means, then the centred x-y sums
        mp = np.zeros(3)
        mx = np.zeros(3)
        for j in range(k):
            for i in range(3):
                mp[i] += p[j, i]
                mx[i] += x[j, i]
        for i in range(3):
            mp[i] /= k
            mx[i] /= k
        c00 = c01 = c10 = c11 = 0.0
        for j in range(k):
            a0, a1 = p[j, 0] - mp[0], p[j, 1] - mp[1]
            b0, b1 = x[j, 0] - mx[0], x[j, 1] - mx[1]
            c00 += a0 * b0
            c01 += a0 * b1
            c10 += a1 * b0
            c11 += a1 * b1
        yaw = math.atan2(c01 - c10, c00 + c11)
        cy, sy = math.cos(yaw), math.sin(yaw)
        dR = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        dt = np.empty(3)
        for i in range(3):
            dt[i] = mx[i] - (dR[i, 0] * mp[0] + dR[i, 1] * mp[1] + dR[i, 2] * mp[2])
        if dof == 0:
            dt[2] = 0.0
        inc = _increment(R, t, dR, dt, corners)
        last_step[0] = _increment(R, t, dR, dt, all_corners)  # every source point's bound
        R, t = _rigid_mul(dR, dt, R, t)
        if inc < tol_m:
            break
    return R, t, it


@njit(cache=True)
def _count(mask: np.ndarray) -> int:
    """How many entries of a boolean mask are set."""
    k = 0
    for v in mask:
        k += v
    return k


@njit(cache=True)
def _memory(n: int) -> tuple:
    """Empty candidate memory for ``n`` source points (see :func:`_icp`)."""
    return (np.empty((n, CANDIDATES), np.int64), np.zeros(n, np.int64), np.full(n, -np.inf),
            np.zeros((n, 3)), np.full(n, np.inf), np.zeros(1), np.full(n, -1, np.int64))


@njit(cache=True)
def _source_mask(lo: int, hi: int, source: np.ndarray, t_tree: KdTree, R: np.ndarray,
                 t: np.ndarray, radius: float, mem: tuple, stack: np.ndarray, sm: np.ndarray
                 ) -> None:
    """``sm[lo:hi]``: which of those source points have a target point within ``radius`` at
    (R, t). A point's remembered candidates answer when one lies within the radius, or when
    every other target point is surely beyond it; otherwise the tree does."""
    cand, n_cand, reach, at, _, _, of_round = mem
    pts = t_tree.points
    for j in range(lo, hi):
        q0 = source[j, 0] * R[0, 0] + source[j, 1] * R[0, 1] + source[j, 2] * R[0, 2] + t[0]
        q1 = source[j, 0] * R[1, 0] + source[j, 1] * R[1, 1] + source[j, 2] * R[1, 2] + t[1]
        q2 = source[j, 0] * R[2, 0] + source[j, 1] * R[2, 1] + source[j, 2] * R[2, 2] + t[2]
        hit = False
        for c in range(n_cand[j]):
            b = cand[j, c]
            dx, dy, dz = pts[b, 0] - q0, pts[b, 1] - q1, pts[b, 2] - q2
            if math.sqrt(dx * dx + dy * dy + dz * dz) <= radius:
                hit = True
                break
        if hit:
            sm[j] = True
        elif of_round[j] == -1 and n_cand[j] > 0 and reach[j] - math.sqrt(
                (q0 - at[j, 0]) ** 2 + (q1 - at[j, 1]) ** 2 + (q2 - at[j, 2]) ** 2
        ) - SLACK_M > radius:
            sm[j] = False
        else:
            sm[j] = kd.any_within(t_tree, q0, q1, q2, radius, stack)


@njit(cache=True)
def _target_mask(lo: int, hi: int, target: np.ndarray, s_tree: KdTree, Ri: np.ndarray,
                 ti: np.ndarray, radius: float, stack: np.ndarray, tm: np.ndarray) -> None:
    """``tm[lo:hi]``: which of those target points have a source point within ``radius``,
    the target taken to the source's frame by (Ri, ti)."""
    for j in range(lo, hi):
        q0 = target[j, 0] * Ri[0, 0] + target[j, 1] * Ri[0, 1] + target[j, 2] * Ri[0, 2] + ti[0]
        q1 = target[j, 0] * Ri[1, 0] + target[j, 1] * Ri[1, 1] + target[j, 2] * Ri[1, 2] + ti[1]
        q2 = target[j, 0] * Ri[2, 0] + target[j, 1] * Ri[2, 1] + target[j, 2] * Ri[2, 2] + ti[2]
        tm[j] = kd.any_within(s_tree, q0, q1, q2, radius, stack)


@njit(cache=True, parallel=True)
def _mask_chunks(chunks: int, source: np.ndarray, target: np.ndarray, s_tree: KdTree,
                 t_tree: KdTree, R: np.ndarray, t: np.ndarray, Ri: np.ndarray, ti: np.ndarray,
                 radius: float, mem: tuple, sm: np.ndarray, tm: np.ndarray) -> None:
    """Both masks in ``chunks`` contiguous ranges on Numba's threads (each entry is
    independent of the others, so the same masks as one range)."""
    ns, nt = source.shape[0], target.shape[0]
    for c in prange(chunks):
        stack = np.empty(kd.STACK, np.int64)
        _source_mask(c * ns // chunks, (c + 1) * ns // chunks, source, t_tree, R, t, radius, mem,
                     stack, sm)
        _target_mask(c * nt // chunks, (c + 1) * nt // chunks, target, s_tree, Ri, ti, radius,
                     stack, tm)


@njit(cache=True)
def _masks(source: np.ndarray, target: np.ndarray, s_tree: KdTree, t_tree: KdTree,
           R: np.ndarray, t: np.ndarray, radius: float, mem: tuple, stack: np.ndarray,
           chunks: int) -> tuple[np.ndarray, np.ndarray]:
    """Which source points have a target point within ``radius`` at (R, t), and which target
    points a source point (``correspondences.overlap_mask`` both ways)."""
    ns, nt = source.shape[0], target.shape[0]
    Ri = R.T.copy()
    ti = np.empty(3)
    for i in range(3):
        ti[i] = -(Ri[i, 0] * t[0] + Ri[i, 1] * t[1] + Ri[i, 2] * t[2])
    sm = np.empty(ns, np.bool_)
    tm = np.empty(nt, np.bool_)
    if chunks > 1 and ns + nt >= 2 * PARALLEL_MIN:
        _mask_chunks(chunks, source, target, s_tree, t_tree, R, t, Ri, ti, radius, mem, sm, tm)
    else:
        _source_mask(0, ns, source, t_tree, R, t, radius, mem, stack, sm)
        _target_mask(0, nt, target, s_tree, Ri, ti, radius, stack, tm)
    return sm, tm


@njit(cache=True)
def overlap_p2p(s_tree: KdTree, t_tree: KdTree, T0: np.ndarray, thresholds: np.ndarray,
                dof: int, max_iterations: int, max_rounds: int, tol_m: float, set_tol: float,
                register_full_first: bool, estimate_radius: float, chunks: int = 1) -> tuple:
    """The whole estimation (see the module) of the source map (``s_tree``'s points) to the
    target (``t_tree``'s). Returns the pose, the final kept fractions of source and target, the
    iterations, the rounds, convergence and the rounds' history as arrays (round, threshold
    (NaN: the full maps), kept source fraction, iterations, motion).

    Both maps are visited in their trees' order, which keeps consecutive searches in the same
    part of the other tree (a map of 12,000 points and its tree outgrow a core's cache); the
    order changes only the order of the sums."""
    source, target = s_tree.points, t_tree.points
    ns, nt = source.shape[0], target.shape[0]
    stack = np.empty(kd.STACK, np.int64)
    stack_d2 = np.empty(kd.STACK)
    R = T0[:3, :3].copy()
    t = T0[:3, 3].copy()
    all_s = np.arange(ns)
    mem = _memory(ns)
    all_corners = _corners(source, all_s)
    nomask = np.zeros(0, np.bool_)
    nocount = np.zeros(0, np.int64)
    h_round = np.zeros(max_rounds + 1, np.int64)
    h_thr = np.zeros(max_rounds + 1)
    h_kept = np.zeros(max_rounds + 1)
    h_iter = np.zeros(max_rounds + 1, np.int64)
    h_move = np.zeros(max_rounds + 1)
    nh = 0
    iters = 0
    if register_full_first:
        R, t, n = _icp(source, all_s, t_tree, nomask, nocount, False, nt, R, t, dof,
                       max_iterations, tol_m, mem, all_corners, 0, stack, stack_d2, chunks)
        iters += n
        h_round[0], h_thr[0], h_kept[0], h_iter[0] = 0, np.nan, 1.0, n
        nh = 1
    prev_s = np.zeros(ns, np.bool_)
    prev_t = np.zeros(nt, np.bool_)
    have_prev = False
    converged = False
    rounds = 0
    nthr = thresholds.shape[0]
    for rnd in range(1, max_rounds + 1):
        rounds = rnd
        thr = thresholds[min(rnd - 1, nthr - 1)]
        sm, tm = _masks(source, target, s_tree, t_tree, R, t, thr, mem, stack, chunks)
        ks, kt_ = _count(sm), _count(tm)
        if ks < MIN_KEPT or kt_ < MIN_KEPT:
            break
        rows = np.flatnonzero(sm)
        counts = kd.active_counts(t_tree, tm)  # the target in tree order: its mask is tm
        Rn, tn, n = _icp(source, rows, t_tree, tm, counts, True, kt_, R, t, dof,
                         max_iterations, tol_m, mem, all_corners, rnd, stack, stack_d2, chunks)
        iters += n
        # the round's motion: T_new @ inv(T), over the kept target's box
        Ri = R.T.copy()
        ti = np.empty(3)
        for i in range(3):
            ti[i] = -(Ri[i, 0] * t[0] + Ri[i, 1] * t[1] + Ri[i, 2] * t[2])
        dR, dt = _rigid_mul(Rn, tn, Ri, ti)
        eye = np.eye(3)
        zero = np.zeros(3)
        moved = _increment(eye, zero, dR, dt, _corners(target, np.flatnonzero(tm)))
        R, t = Rn, tn
        h_round[nh], h_thr[nh], h_kept[nh], h_iter[nh], h_move[nh] = rnd, thr, ks / ns, n, moved
        nh += 1
        last = rnd >= nthr
        if last and have_prev:
            ds = 0
            for j in range(ns):
                ds += sm[j] != prev_s[j]
            dtc = 0
            for j in range(nt):
                dtc += tm[j] != prev_t[j]
            if ds / ns + dtc / nt <= set_tol and moved < 10.0 * tol_m:
                converged = True
                break
        if last:
            prev_s, prev_t = sm, tm
            have_prev = True
    sm, tm = _masks(source, target, s_tree, t_tree, R, t, estimate_radius, mem, stack,
                    chunks)
    ks, kt_ = _count(sm), _count(tm)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return (T, ks / ns, kt_ / nt, iters, rounds, converged, h_round[:nh], h_thr[:nh],
            h_kept[:nh], h_iter[:nh], h_move[:nh])


__all__ = ["DOF_CODES", "overlap_p2p"]
