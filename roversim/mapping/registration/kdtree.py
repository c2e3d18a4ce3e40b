"""An exact k-d tree compiled with Numba, for the ICP loops that run entirely in compiled code.

The same exact nearest neighbour as small_gicp's tree (the one :class:`NNTree` wraps), but
callable from inside a compiled loop, so an ICP iteration costs no Python call: the study's
method makes about a hundred k-d tree passes per registration over maps of a thousand points,
where the Python and NumPy calls around each pass took as long as the pass itself.

Two additions make the search cheaper than a cold query without changing its answer:

- a **warm start**: the caller may pass a point already known (the previous iteration's
  neighbour); its distance bounds the search, and only a strictly nearer point replaces it;
- an **active mask**: a query may skip points (the non-overlap that overlap estimation deleted),
  with every node's count of active points, so a subtree with none is never entered; one tree
  over the full map then serves every trimmed round, instead of a tree per round.

Layout: points reordered so that each node's points are contiguous (``start``..``end``), axis-aligned
node boxes (the exact lower bound of any point's distance in a node), median splits along the
box's widest axis, leaves of at most ``LEAF_SIZE`` points (Friedman, Bentley & Finkel 1977).
Ties between equally distant points, which do not occur on measured maps, may resolve differently
from small_gicp's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

LEAF_SIZE = 8
STACK = 128  # depth-first stack; a median split tree over 2^40 points needs 2 x 40


class KdTree(NamedTuple):
    """A compiled tree's arrays (see the module): points in tree order, their original rows,
    node boxes, children (``-1`` on a leaf) and point ranges."""

    points: np.ndarray
    rows: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    left: np.ndarray
    right: np.ndarray
    start: np.ndarray
    end: np.ndarray


@njit(cache=True)
def _build(points: np.ndarray, leaf_size: int):  # noqa: ANN202
    n = points.shape[0]
    perm = np.arange(n)
    m = 2 * (2 * n // leaf_size + 2)
    lo = np.zeros((m, 3))
    hi = np.zeros((m, 3))
    left = np.full(m, -1, np.int64)
    right = np.full(m, -1, np.int64)
    start = np.zeros(m, np.int64)
    end = np.zeros(m, np.int64)
    end[0] = n
    count = 1
    stack = np.zeros(m, np.int64)
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        s, e = start[node], end[node]
        for d in range(3):
            lo[node, d] = np.inf
            hi[node, d] = -np.inf
        for k in range(s, e):
            for d in range(3):
                v = points[perm[k], d]
                lo[node, d] = min(lo[node, d], v)
                hi[node, d] = max(hi[node, d], v)
        if e - s <= leaf_size:
            continue
        dim = 0
        for d in range(1, 3):
            if hi[node, d] - lo[node, d] > hi[node, dim] - lo[node, dim]:
                dim = d
        if hi[node, dim] - lo[node, dim] <= 0.0:  # all points equal: one leaf
            continue
        seg = perm[s:e].copy()
        order = np.argsort(points[seg, dim], kind="mergesort")
        perm[s:e] = seg[order]
        mid = s + (e - s) // 2
        a, b = count, count + 1
        count += 2
        start[a], end[a], start[b], end[b] = s, mid, mid, e
        left[node], right[node] = a, b
        stack[top] = a
        stack[top + 1] = b
        top += 2
    pts = np.empty((n, 3))
    for k in range(n):
        for d in range(3):
            pts[k, d] = points[perm[k], d]
    return (pts, perm, lo[:count].copy(), hi[:count].copy(), left[:count].copy(),
            right[:count].copy(), start[:count].copy(), end[:count].copy())


def build(points: np.ndarray) -> KdTree:
    """A compiled tree over ``(N, 3)`` finite points (N >= 1)."""
    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f"a k-d tree needs (N >= 1, 3) points, got shape {p.shape}")
    return KdTree(*_build(p, LEAF_SIZE))


@njit(cache=True, inline="always")
def box_d2(lo: np.ndarray, hi: np.ndarray, node: int, x: float, y: float, z: float) -> float:
    """Squared distance from a point to a node's box (0 inside); branch-free."""
    v = max(lo[node, 0] - x, x - hi[node, 0], 0.0)
    d2 = v * v
    v = max(lo[node, 1] - y, y - hi[node, 1], 0.0)
    d2 += v * v
    v = max(lo[node, 2] - z, z - hi[node, 2], 0.0)
    return d2 + v * v


@njit(cache=True)
def active_counts(tree: KdTree, active: np.ndarray) -> np.ndarray:
    """Active points per node (``active`` in tree order); children come after their parent."""
    m = tree.left.shape[0]
    c = np.zeros(m, np.int64)
    for node in range(m - 1, -1, -1):
        if tree.left[node] < 0:
            k = 0
            for i in range(tree.start[node], tree.end[node]):
                if active[i]:
                    k += 1
            c[node] = k
        else:
            c[node] = c[tree.left[node]] + c[tree.right[node]]
    return c


@njit(cache=True, inline="always")
def nearest_one(tree: KdTree, x: float, y: float, z: float, best_i: int, best2: float,
                active: np.ndarray, counts: np.ndarray, masked: bool, stack: np.ndarray,
                stack_d2: np.ndarray) -> tuple[int, float]:
    """The nearest (active) point to ``(x, y, z)``, in tree order, and its squared distance.

    ``best_i`` / ``best2``: a known point and its squared distance (``-1`` / ``inf`` for none);
    only a strictly nearer point replaces it. ``masked``: skip points where ``active`` is False
    (``counts`` from :func:`active_counts`). ``stack`` / ``stack_d2``: scratch of ``STACK``
    entries (the caller's, so a query allocates nothing)."""
    pts, lo, hi = tree.points, tree.lo, tree.hi
    left, right, start, end = tree.left, tree.right, tree.start, tree.end
    stack[0] = 0
    stack_d2[0] = box_d2(lo, hi, 0, x, y, z)
    top = 1
    while top > 0:
        top -= 1
        if stack_d2[top] >= best2:
            continue
        node = stack[top]
        a = left[node]
        if a < 0:
            for i in range(start[node], end[node]):
                if masked and not active[i]:
                    continue
                dx = pts[i, 0] - x
                dy = pts[i, 1] - y
                dz = pts[i, 2] - z
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < best2:
                    best2 = d2
                    best_i = i
            continue
        b = right[node]
        da = box_d2(lo, hi, a, x, y, z)
        db = box_d2(lo, hi, b, x, y, z)
        if masked:
            if counts[a] == 0:
                da = np.inf
            if counts[b] == 0:
                db = np.inf
        if da <= db:  # the nearer child on top: searched first
            if db < best2:
                stack[top] = b
                stack_d2[top] = db
                top += 1
            if da < best2:
                stack[top] = a
                stack_d2[top] = da
                top += 1
        else:
            if da < best2:
                stack[top] = a
                stack_d2[top] = da
                top += 1
            if db < best2:
                stack[top] = b
                stack_d2[top] = db
                top += 1
    return best_i, best2


@njit(cache=True)
def nearest_k(tree: KdTree, x: float, y: float, z: float, active: np.ndarray,
              counts: np.ndarray, masked: bool, stack: np.ndarray, stack_d2: np.ndarray,
              out_i: np.ndarray, out_d2: np.ndarray) -> int:
    """The ``len(out_i)`` nearest (active) points to ``(x, y, z)``, nearest first, in tree order
    into ``out_i`` and their squared distances into ``out_d2``; returns how many were found
    (fewer only when the tree has fewer active points). Every other point is at least as far
    as the last one found."""
    pts, lo, hi = tree.points, tree.lo, tree.hi
    left, right, start, end = tree.left, tree.right, tree.start, tree.end
    k = out_i.shape[0]
    found = 0
    worst = np.inf
    stack[0] = 0
    stack_d2[0] = box_d2(lo, hi, 0, x, y, z)
    top = 1
    while top > 0:
        top -= 1
        if stack_d2[top] >= worst:
            continue
        node = stack[top]
        a = left[node]
        if a < 0:
            for i in range(start[node], end[node]):
                if masked and not active[i]:
                    continue
                dx = pts[i, 0] - x
                dy = pts[i, 1] - y
                dz = pts[i, 2] - z
                d2 = dx * dx + dy * dy + dz * dz
                if found == k and d2 >= worst:
                    continue
                m = found if found < k else k - 1  # insertion into the sorted list
                while m > 0 and out_d2[m - 1] > d2:
                    out_d2[m] = out_d2[m - 1]
                    out_i[m] = out_i[m - 1]
                    m -= 1
                out_d2[m] = d2
                out_i[m] = i
                if found < k:
                    found += 1
                if found == k:
                    worst = out_d2[k - 1]
            continue
        b = right[node]
        da = box_d2(lo, hi, a, x, y, z)
        db = box_d2(lo, hi, b, x, y, z)
        if masked:
            if counts[a] == 0:
                da = np.inf
            if counts[b] == 0:
                db = np.inf
        if da > db:  # the nearer child on top: searched first
            a, b, da, db = b, a, db, da
        if db < worst:
            stack[top] = b
            stack_d2[top] = db
            top += 1
        if da < worst:
            stack[top] = a
            stack_d2[top] = da
            top += 1
    return found


@njit(cache=True, inline="always")
def any_within(tree: KdTree, x: float, y: float, z: float, radius: float,
               stack: np.ndarray) -> bool:
    """Whether some point lies within ``radius`` of ``(x, y, z)`` (``sqrt(d2) <= radius``, as a
    nearest-neighbour distance compared with a bound)."""
    pts, lo, hi = tree.points, tree.lo, tree.hi
    left, start, end = tree.left, tree.start, tree.end
    bound = radius * radius * (1.0 + 1e-9) + 1e-300  # prune only boxes surely beyond
    if box_d2(lo, hi, 0, x, y, z) > bound:
        return False
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        a = left[node]
        if a < 0:
            for i in range(start[node], end[node]):
                dx = pts[i, 0] - x
                dy = pts[i, 1] - y
                dz = pts[i, 2] - z
                if math.sqrt(dx * dx + dy * dy + dz * dz) <= radius:
                    return True
            continue
        b = tree.right[node]
        da = box_d2(lo, hi, a, x, y, z)
        db = box_d2(lo, hi, b, x, y, z)
        if da > db:  # the nearer child on top
            a, b, da, db = b, a, db, da
        if db <= bound:
            stack[top] = b
            top += 1
        if da <= bound:
            stack[top] = a
            top += 1
    return False


@njit(cache=True)
def nearest_all(tree: KdTree, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point (original row) and distance of every query: a cold search each."""
    n = queries.shape[0]
    idx = np.empty(n, np.int64)
    dist = np.empty(n)
    none = np.zeros(0, np.bool_)
    nocount = np.zeros(0, np.int64)
    stack = np.empty(STACK, np.int64)
    stack_d2 = np.empty(STACK)
    for k in range(n):
        i, d2 = nearest_one(tree, queries[k, 0], queries[k, 1], queries[k, 2], -1, np.inf,
                            none, nocount, False, stack, stack_d2)
        idx[k] = tree.rows[i]
        dist[k] = math.sqrt(d2)
    return dist, idx


@njit(cache=True)
def within_all(tree: KdTree, queries: np.ndarray, radius: float) -> np.ndarray:
    """Which queries have a point within ``radius``."""
    n = queries.shape[0]
    out = np.empty(n, np.bool_)
    stack = np.empty(STACK, np.int64)
    for k in range(n):
        out[k] = any_within(tree, queries[k, 0], queries[k, 1], queries[k, 2], radius, stack)
    return out


__all__ = ["KdTree", "active_counts", "any_within", "build", "nearest_all", "nearest_one",
           "nearest_k", "within_all"]
