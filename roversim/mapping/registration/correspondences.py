"""Nearest-neighbour correspondences, normals and voxel thinning: the hot path of every ICP here.

One :class:`NNTree` is built per map and reused for every iteration and every
overlap-estimation round; queries are batched over all source points and always single-threaded,
so results and timings are the same on any machine. The study uses a k-d tree for the same
reason: correspondence search dominates ICP's cost (the study, section 4).

Nearest-neighbour queries go to small_gicp's k-d tree (nanoflann-style, exact, C++), measured
2.5x faster here than :class:`scipy.spatial.cKDTree` on 3,000-point maps with identical indices
(``tests/test_registration.py`` checks them against scipy); k-nearest queries (normals) use a
scipy tree built on first use.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from roversim.arrays import finite_rows

WORKERS = 1  # deterministic and fair on a shared 2-core machine

try:  # small_gicp is a declared dependency; scipy stays the fallback so the code never breaks
    import small_gicp as _sg
except ImportError:  # pragma: no cover - exercised only where the wheel is missing
    _sg = None


def as_points(points: np.ndarray, dims: int) -> np.ndarray:
    """``(N, 3)`` float64 points; 2-column input is padded with z = 0, and ``dims == 2`` zeroes z."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"points must be an (N, 2) or (N, 3) array, got shape {p.shape}")
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    elif dims == 2:
        p = np.column_stack([p[:, :2], np.zeros(len(p))])
    finite = finite_rows(p)
    return p if finite.all() else p[finite]


class NNTree:
    """A k-d tree over ``(N, 3)`` points: exact nearest neighbours, and k-nearest for normals."""

    def __init__(self, points: np.ndarray, backend: str = "auto") -> None:
        self.points = np.ascontiguousarray(points, dtype=np.float64)
        self.n = len(self.points)
        self.backend = ("small_gicp" if _sg is not None else "scipy") if backend == "auto" else backend
        self._sg = _sg.KdTree(self.points, num_threads=1) if self.backend == "small_gicp" else None
        self._ck: cKDTree | None = None
        self._compiled = None

    @property
    def compiled(self):  # noqa: ANN201 - a kdtree.KdTree (imports Numba on first use)
        """The same points in the compiled k-d tree (``kdtree``), built on first use, for the
        loops that run in compiled code."""
        if self._compiled is None:
            from roversim.mapping.registration import kdtree

            self._compiled = kdtree.build(self.points)
        return self._compiled

    @property
    def scipy(self) -> cKDTree:
        """The scipy tree (built on first use), for k-nearest and ball queries."""
        if self._ck is None:
            self._ck = cKDTree(self.points, leafsize=16, balanced_tree=False, compact_nodes=False)
        return self._ck

    def nearest(self, points: np.ndarray, max_distance: float = np.inf
                ) -> tuple[np.ndarray, np.ndarray]:
        """``(distance, index)`` of each query's nearest point; ``inf`` / ``n`` beyond the bound."""
        if self._sg is None:
            return self.scipy.query(points, k=1, distance_upper_bound=max_distance,
                                    workers=WORKERS)
        q = np.ascontiguousarray(points, dtype=np.float64)
        # the k = 1 search returns numpy arrays (the nearest-neighbour call builds Python lists,
        # about a fifth of its time here); same tree, same neighbours; -1 (unsigned) = none
        idx, sq = self._sg.batch_knn_search(q, 1, num_threads=1)
        idx = idx.reshape(-1).view(np.int64)
        d = np.sqrt(sq.reshape(-1), out=sq.reshape(-1))
        far = ~(d <= max_distance)  # beyond the bound, or NaN (a NaN query)
        far |= idx < 0
        if far.any():
            d[far] = np.inf
            idx[far] = self.n
        return d, idx

    def query(self, points: np.ndarray, k: int = 1, **kw):  # noqa: ANN003, ANN201
        """scipy's ``cKDTree.query`` (single-threaded)."""
        kw.setdefault("workers", WORKERS)
        return self.scipy.query(points, k=k, **kw)


def build_tree(points: np.ndarray) -> NNTree:
    """A k-d tree over ``points``."""
    return NNTree(points)


def nearest(tree: NNTree | cKDTree, points: np.ndarray,
            max_distance: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """Nearest tree point of each query point: ``(distance, index)``.

    Beyond ``max_distance`` the distance is ``inf`` and the index ``tree.n`` (scipy's convention).
    """
    if isinstance(tree, NNTree):
        return tree.nearest(points, max_distance)
    return tree.query(points, k=1, distance_upper_bound=max_distance, workers=WORKERS)


def voxel_sample(points: np.ndarray, voxel: float, rng: np.random.Generator) -> np.ndarray:
    """One point drawn at random from each cubic voxel of side ``voxel`` (an even density).

    Unlike voxel centroids, the kept points are real measurements off any lattice. Centroids of
    a dense patch sit at the voxel centres, so two maps thinned in their own frames share a
    5 cm lattice and ICP locks onto it (measured: errors of exactly ``spacing mod voxel``); and
    two captures from one camera share their pixel pattern on flat ground, which pulls ICP to
    the pose where the two footprints coincide. A random pick per voxel breaks both.
    """
    if voxel <= 0 or len(points) == 0:
        return points
    cols = []  # voxel index per axis from its lowest one; 1-D passes (strided ones are slow)
    for j in range(3):
        k = points[:, j] / voxel
        np.floor(k, out=k)
        k -= k.min()
        cols.append(k.astype(np.int64))
    span = np.array([int(c.max()) + 1 for c in cols], dtype=np.int64)
    flat = cols[0] * span[1]
    flat += cols[1]
    flat *= span[2]
    flat += cols[2]
    rank = rng.permutation(len(points))  # a random priority; the highest per voxel is kept
    size = int(span.prod())
    if size <= 4 * len(points) + 1_000_000:  # dense table: O(N)
        best = np.full(size, -1, dtype=np.int64)
        np.maximum.at(best, flat, rank)
        winners = best[best >= 0]
    else:  # sparse voxels: sort instead
        order = np.lexsort((rank, flat))
        last = np.r_[flat[order][1:] != flat[order][:-1], True]
        winners = rank[order[last]]
    inv = np.empty_like(rank)
    inv[rank] = np.arange(len(rank))
    return points[np.sort(inv[winners])]


def estimate_normals(points: np.ndarray, tree: NNTree | None = None, k: int = 12,
                     dims: int = 3, with_variation: bool = False
                     ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Unit surface normals by PCA of the ``k`` nearest neighbours (batched ``eigh``).

    3D normals are oriented towards +z (maps are seen from above); with ``dims == 2`` the points
    are planar scans and the normals are in-plane line normals (z component 0). With
    ``with_variation`` also returns the surface variation ``l0 / (l0 + l1 + l2)`` of each
    neighbourhood (0 on a clean plane, 1/3 for isotropic noise): how much to trust the normal.
    """
    n = len(points)
    if n == 0:
        return (np.zeros((0, 3)), np.zeros(0)) if with_variation else np.zeros((0, 3))
    tree = build_tree(points) if tree is None else tree
    k = int(min(k, n))
    _, idx = tree.query(points, k=k, workers=WORKERS)
    idx = idx.reshape(n, k)
    nb = points[idx][:, :, :dims]
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    vals, vecs = np.linalg.eigh(cov)
    normal = vecs[:, :, 0]
    out = np.zeros((n, 3))
    out[:, :dims] = normal
    if dims == 3:
        out[out[:, 2] < 0] *= -1.0
    if with_variation:
        var = np.maximum(vals[:, 0], 0.0) / np.maximum(vals.sum(axis=1), 1e-300)
        return out, var
    return out


def overlap_mask(moved_source: np.ndarray, target_tree: NNTree, radius: float) -> np.ndarray:
    """Which source points (already in the target frame) have a target point within ``radius``."""
    d, _ = nearest(target_tree, moved_source, radius)
    return np.isfinite(d)


def overlap_fraction(moved_source: np.ndarray, target_tree: NNTree, radius: float) -> float:
    """Fraction of source points with a target point within ``radius`` (the overlap ratio)."""
    if len(moved_source) == 0:
        return 0.0
    return float(overlap_mask(moved_source, target_tree, radius).mean())
