"""Global initialisation: a yaw sweep of FFT masked normalised cross-correlation of height grids,
or Open3D FPFH + FGR.

**Grid search** (default): both maps are rasterised into 2.5D grids of ``resolution`` cells
(mean height per cell, NaN where no point fell) on one lattice of the target frame. For each
candidate yaw about the source map's origin (the rover's position at capture, where odometry's
heading error acts) the source grid is correlated with the target grid over every integer cell
shift by the masked normalised cross-correlation of Padfield (2012, "Masked object registration
in the Fourier domain", IEEE TIP 21(5)): six FFT correlations give, at every shift, the NCC over
the cells both grids observe (only the shifts within ``max_offset_m`` are needed, so each
yaw correlates the source with the target cropped to the cells those shifts reach: a circular
correlation of that size is exact there and about 2x cheaper than the full one). The best
(yaw, shift) whose common area is at least ``min_overlap`` of the source's cells wins; a parabola
through the neighbouring scores refines it below a cell and below a yaw step, and the height offset
is the median difference over the common cells.

Planar scans (``dof="2d"``) carry no height: their grids are occupancy (1 where a point fell).
Heights make the search blind to how each sensor sampled the ground (a flat patch is flat
whatever the pixel pattern), which is what traps point-based ICP on flat ground: two captures
from one camera share their sampling pattern, so point-to-point distances are smallest when the
two footprints coincide. In the synthetic test of the package docstring: grid search
(yaw +/-35 deg in 1 deg steps, 10 cm max-height grids) then point-to-plane or GICP, 90/90.

**FPFH + FGR**: Open3D's Fast Global Registration (Zhou, Park & Koltun 2016) on FPFH features of
10 cm voxels (90/90 in the same test; 57 % on a symmetric field of cylinders on flat ground).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sfft

from roversim._open3d import o3d
from roversim.geometry import rot_z
from roversim.mapping.registration.gicp import project_dof

INITIALIZERS = ("none", "grid", "fpfh_fgr")


@dataclass
class InitResult:
    T: np.ndarray
    score: float
    overlap_cells: float
    yaw_rad: float
    shift_m: tuple[float, float]
    alternatives: list[np.ndarray] = field(default_factory=list)  # runner-up poses, best first
    # the coarse level's best score over its best away from the winning peak (another yaw more
    # than RUNNER_UP_YAW_STEPS steps off, or a shift more than RUNNER_UP_CELLS cells off): how
    # unique the answer is (1 = a tie; NaN = nothing else scored)
    peak_ratio: float = float("nan")


@dataclass
class HeightGrid:
    """Mean height per cell on the lattice ``(i0 + row, j0 + col) * res`` (y rows, x columns)."""

    i0: int
    j0: int
    res: float
    h: np.ndarray
    mask: np.ndarray


def rasterise(points: np.ndarray, res: float, occupancy: bool = False) -> HeightGrid:
    """Mean height of the points in each ``res`` cell (NaN-free: 0 where masked out).

    With ``occupancy`` (planar scans, where height says nothing) the value is 1 in cells that
    hold a point and 0 elsewhere, and every cell of the box counts as observed.
    """
    p = np.asarray(points, float)
    return rasterise_columns(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                             np.ascontiguousarray(p[:, 2]), res, occupancy)


def rasterise_columns(x: np.ndarray, y: np.ndarray, z: np.ndarray, res: float,
                      occupancy: bool = False) -> HeightGrid:
    """:func:`rasterise` of points given as three contiguous columns (the grid search's inner
    loop: 1-D passes are several times faster than strided ones on (N, 3) arrays)."""
    i = np.floor(y / res).astype(np.int64)
    j = np.floor(x / res).astype(np.int64)
    i0, j0 = int(i.min()), int(j.min())
    i -= i0
    j -= j0
    ny, nx = int(i.max()) + 1, int(j.max()) + 1
    flat = i * nx + j
    cnt = np.bincount(flat, minlength=nx * ny)
    s = np.bincount(flat, weights=z, minlength=nx * ny)
    mask = cnt > 0
    h = np.where(mask, s / np.maximum(cnt, 1), 0.0)
    if occupancy:
        h = mask.astype(float)
        mask = np.ones_like(mask)
    return HeightGrid(i0, j0, res, h.reshape(ny, nx), mask.reshape(ny, nx))


def _fast_len(n: int) -> int:
    return sfft.next_fast_len(max(int(n), 2), real=True)


class _Target:
    """The target grid's terms of Padfield's NCC (mask, mean-free heights f and f^2), kept for
    every yaw; each yaw crops them to the cells its shift window can reach."""

    def __init__(self, g: HeightGrid) -> None:
        self.g = g
        m = g.mask.astype(float)
        f = (g.h - (g.h[g.mask].mean() if g.mask.any() else 0.0)) * m
        self.terms = np.stack([m, f, f * f])


def _crop(a: np.ndarray, r0: int, nr: int, c0: int, nc: int) -> np.ndarray:
    """``a[..., r0:r0+nr, c0:c0+nc]`` with zeros wherever that lies outside ``a``."""
    out = np.zeros(a.shape[:-2] + (nr, nc))
    H, W = a.shape[-2:]
    rs, re_ = max(r0, 0), min(r0 + nr, H)
    cs, ce = max(c0, 0), min(c0 + nc, W)
    if rs < re_ and cs < ce:
        out[..., rs - r0:re_ - r0, cs - c0:ce - c0] = a[..., rs:re_, cs:ce]
    return out


def window_ncc(target: _Target, moving: HeightGrid, di0: int, K: int, dj0: int, L: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """NCC and overlap count of ``moving`` over ``target`` for the lattice shifts
    ``di0 .. di0+K-1`` (rows) x ``dj0 .. dj0+L-1`` (columns): entry ``[k, l]`` puts moving's
    lattice cell (i, j) on the target's (i + di0 + k, j + dj0 + l).

    Padfield's (2012) six correlations, computed only where the window needs them: the target
    is cropped to the cells these shifts can reach (moving's size + K - 1 rows), so a circular
    correlation of that size is exact on the window (no index wraps) - about half the FFT size
    per axis of the full linear correlation on these maps.
    """
    Hm, Wm = moving.h.shape
    nr, nc = Hm + K - 1, Wm + L - 1
    shape = (_fast_len(nr), _fast_len(nc))
    fixed = _crop(target.terms, moving.i0 + di0 - target.g.i0, nr,
                  moving.j0 + dj0 - target.g.j0, nc)
    m = moving.mask.astype(float)
    g = (moving.h - (moving.h[moving.mask].mean() if moving.mask.any() else 0.0)) * m
    FM, FF, FF2 = sfft.rfft2(fixed, shape, workers=1)
    GM, GG, GG2 = np.conj(sfft.rfft2(np.stack([m, g, g * g]), shape, workers=1))
    prods = np.stack([FM * GM, FF * GM, FM * GG, FF2 * GM, FM * GG2, FF * GG])
    n, sf, sg, sff, sgg, sfg = sfft.irfft2(prods, shape, workers=1)[:, :K, :L]
    n = np.rint(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        num = sfg - sf * sg / n
        vf = sff - sf * sf / n
        vg = sgg - sg * sg / n
        den = np.sqrt(np.maximum(vf, 0.0) * np.maximum(vg, 0.0))
        ncc = np.where((n > 0) & (den > 1e-12), num / den, -1.0)
    return ncc, n


def _parabola(y_minus: float, y0: float, y_plus: float) -> float:
    """Offset in (-0.5, 0.5) of the vertex of the parabola through three equally spaced values."""
    d = y_minus - 2.0 * y0 + y_plus
    if not np.isfinite(d) or d >= 0:
        return 0.0
    return float(np.clip(0.5 * (y_minus - y_plus) / d, -0.5, 0.5))


RUNNER_UP_CELLS = 3  # a runner-up peak lies at least this many cells from the winner ...
RUNNER_UP_YAW_STEPS = 2  # ... or more than this many yaw steps away


def _sweep(moved0: np.ndarray, origin: np.ndarray, tgt: HeightGrid, fixed: _Target,
           yaws: np.ndarray, centre: tuple[float, float], window_m: float,
           min_overlap: float, occupancy: bool = False,
           runners_up: list | None = None, max_runners_up: int = 0,
           second: list | None = None) -> tuple[float, float, float, float, float]:
    """Best (score, yaw, sx, sy, common fraction) over ``yaws`` and shifts within ``window_m``
    of ``centre``, with sub-cell / sub-step parabola refinement. With ``runners_up`` (a list),
    also appends the (yaw, sx, sy) of up to ``max_runners_up`` other yaw peaks, best first.
    With ``second`` (a list), appends the best score away from the winning peak (see
    :attr:`InitResult.peak_ratio`)."""
    res = tgt.res
    # the lattice shifts (cells) within the window: the same for every yaw
    di0 = int(np.ceil((centre[1] - window_m) / res - 1e-9))
    dj0 = int(np.ceil((centre[0] - window_m) / res - 1e-9))
    K = int(np.floor((centre[1] + window_m) / res + 1e-9)) - di0 + 1
    L = int(np.floor((centre[0] + window_m) / res + 1e-9)) - dj0 + 1
    if K <= 0 or L <= 0:  # no lattice shift lies in the window
        return -np.inf, 0.0, 0.0, 0.0, 0.0
    di, dj = di0 + np.arange(K), dj0 + np.arange(L)
    scores = np.full(len(yaws), -np.inf)
    per = []  # per yaw: (scores over the window, best row, best column, common fraction)
    rx = np.ascontiguousarray(moved0[:, 0] - origin[0])  # about the origin, one column each
    ry = np.ascontiguousarray(moved0[:, 1] - origin[1])
    z = np.ascontiguousarray(moved0[:, 2])
    for k, yaw in enumerate(yaws):
        c, s_ = np.cos(float(yaw)), np.sin(float(yaw))
        x = rx * c
        x -= ry * s_
        x += origin[0]
        y = rx * s_
        y += ry * c
        y += origin[1]
        mov = rasterise_columns(x, y, z, res, occupancy)
        ncc, n = window_ncc(fixed, mov, di0, K, dj0, L)
        sc = np.where(n >= min_overlap * mov.mask.sum(), ncc, -np.inf)
        a, b = np.unravel_index(int(np.argmax(sc)), sc.shape)
        scores[k] = sc[a, b]
        per.append((sc, a, b, n[a, b] / max(mov.mask.sum(), 1)))
    k = int(np.argmax(scores))
    if not np.isfinite(scores[k]) or scores[k] <= -1.0 + 1e-9:  # no shift had any contrast
        return -np.inf, 0.0, 0.0, 0.0, 0.0
    if runners_up is not None:  # other yaw peaks (local maxima over yaw), best first
        peaks = [j for j in range(len(yaws)) if j != k and np.isfinite(scores[j])
                 and scores[j] >= scores[max(j - 1, 0)] and scores[j] >= scores[min(j + 1, len(yaws) - 1)]
                 and abs(j - k) > 2]
        for j in sorted(peaks, key=lambda j: -scores[j]):
            if len(runners_up) >= max_runners_up:
                break
            _, aj, bj, _ = per[j]
            runners_up.append((float(yaws[j]), float(dj[bj] * res), float(di[aj] * res)))
    sc, a, b, frac = per[k]
    if second is not None:
        far = np.abs(np.arange(len(yaws)) - k) > RUNNER_UP_YAW_STEPS
        rr, cc = np.ogrid[:sc.shape[0], :sc.shape[1]]
        away = np.maximum(np.abs(rr - a), np.abs(cc - b)) > RUNNER_UP_CELLS
        best_away = max(scores[far].max(initial=-np.inf), sc[away].max(initial=-np.inf))
        second.append(float(best_away) if (far.any() or away.any()) else float("nan"))

    def nb(i: int, j: int) -> float:
        if 0 <= i < sc.shape[0] and 0 <= j < sc.shape[1]:
            return float(sc[i, j])
        return -np.inf

    fa = _parabola(nb(a - 1, b), sc[a, b], nb(a + 1, b))
    fb = _parabola(nb(a, b - 1), sc[a, b], nb(a, b + 1))
    fk = 0.0
    if 0 < k < len(yaws) - 1:
        fk = _parabola(scores[k - 1], scores[k], scores[k + 1])
    step = float(yaws[1] - yaws[0]) if len(yaws) > 1 else 0.0
    return (float(scores[k]), float(yaws[k] + fk * step), float((dj[b] + fb) * res),
            float((di[a] + fa) * res), float(frac))


def grid_search(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *,
                resolution: float = 0.05, yaw_range_deg: float = 35.0, yaw_step_deg: float = 1.0,
                max_offset_m: float = 1.0, min_overlap: float = 0.55,
                coarse_resolution: float = 0.1, coarse_step_deg: float = 2.0,
                dof: str = "3d", candidates: int = 1,
                levels: list[tuple[float, float]] | None = None) -> InitResult:
    """Best (yaw, x, y[, z]) correction of ``T0`` by masked NCC of height grids (see module).

    Two levels: ``coarse_resolution`` cells and ``coarse_step_deg`` yaw steps over the whole
    range (+/-``yaw_range_deg``, shifts within ``max_offset_m``), then ``resolution`` cells and
    ``yaw_step_deg`` steps within one coarse step and two coarse cells of the coarse answer.
    A ``coarse_resolution`` equal to ``resolution`` (or 0) makes it one level; ``levels`` (a list
    of (cell m, yaw step deg), coarse first) replaces both by a pyramid. ``candidates``
    > 1 also returns, as ``alternatives``, the poses of the next best yaw peaks of the coarse
    level (at coarse precision): on fields with few rocks a wrong peak can win by a little, and
    a refinement from each candidate tells them apart (``register``).
    """
    moved0 = source @ T0[:3, :3].T + T0[:3, 3]
    origin = T0[:3, 3].copy()  # the source frame's origin in the target frame

    occ = dof == "2d"

    def level(res: float, yaws: np.ndarray, centre: tuple[float, float], window: float,
              runners: list | None = None, second: list | None = None
              ) -> tuple[HeightGrid, tuple[float, float, float, float, float]]:
        tgt = rasterise(target, res, occ)
        return tgt, _sweep(moved0, origin, tgt, _Target(tgt), yaws, centre, window,
                           min_overlap, occ, runners, candidates - 1, second)

    if levels is None:
        two = coarse_resolution > resolution and coarse_step_deg > yaw_step_deg
        levels = ([(coarse_resolution, coarse_step_deg), (resolution, yaw_step_deg)] if two
                  else [(resolution, yaw_step_deg)])
    (c_res, c_step), finer = levels[0], levels[1:]
    yaws = np.deg2rad(np.arange(-yaw_range_deg, yaw_range_deg + 1e-9, c_step))
    runners: list = []
    second: list = []
    coarse_tgt, (score, yaw, sx, sy, frac) = level(c_res, yaws, (0.0, 0.0), max_offset_m, runners,
                                                   second)
    coarse_score = score
    tgt = coarse_tgt
    if not np.isfinite(score):
        return InitResult(np.array(T0, float), -1.0, 0.0, 0.0, (0.0, 0.0))
    prev_res, prev_step = c_res, c_step
    for res_k, step_k in finer:  # each level: within one step and two cells of the last answer
        fine = yaw + np.deg2rad(np.arange(-prev_step, prev_step + 1e-9, step_k))
        tgt_k, best = level(res_k, fine, (sx, sy), 2.0 * prev_res)
        if np.isfinite(best[0]):
            tgt = tgt_k
            score, yaw, sx, sy, frac = best
        prev_res, prev_step = res_k, step_k

    def placed(yaw_: float, sx_: float, sy_: float, grid: HeightGrid) -> np.ndarray:
        C = np.eye(4)  # rotate about the source origin, then shift
        C[:3, :3] = rot_z(yaw_)
        C[:3, 3] = origin - C[:3, :3] @ origin + np.array([sx_, sy_, 0.0])
        T_ = C @ T0
        if dof != "2d":
            T_[2, 3] += _height_offset(source @ T_[:3, :3].T + T_[:3, 3], grid)
        return T_

    T = placed(yaw, sx, sy, tgt)
    alts = [placed(y_, x_, s_, coarse_tgt) for y_, x_, s_ in runners]
    ratio = float("nan")
    if second and np.isfinite(second[0]) and coarse_score > 0:
        ratio = coarse_score / max(second[0], 1e-6) if second[0] > 0 else np.inf
    return InitResult(T, score, float(frac), yaw, (float(sx), float(sy)), alts, ratio)


def _height_offset(moved: np.ndarray, tgt: HeightGrid) -> float:
    """Median (target - source) mean-height difference over the cells both observe."""
    src = rasterise(moved, tgt.res)
    r0, c0 = src.i0 - tgt.i0, src.j0 - tgt.j0
    H, W = src.h.shape
    rows = np.arange(H) + r0
    cols = np.arange(W) + c0
    okr = (rows >= 0) & (rows < tgt.h.shape[0])
    okc = (cols >= 0) & (cols < tgt.h.shape[1])
    if not okr.any() or not okc.any():
        return 0.0
    ss = src.h[np.ix_(okr, okc)]
    sm = src.mask[np.ix_(okr, okc)]
    tt = tgt.h[np.ix_(rows[okr], cols[okc])]
    tm = tgt.mask[np.ix_(rows[okr], cols[okc])]
    both = sm & tm
    return float(np.median(tt[both] - ss[both])) if both.any() else 0.0


def fpfh_fgr(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *, voxel_m: float = 0.1,
             dof: str = "3d") -> InitResult:
    """Open3D FPFH features + Fast Global Registration, from the source placed by ``T0``."""

    reg = o3d.pipelines.registration

    def prep(p: np.ndarray) -> tuple[o3d.geometry.PointCloud, o3d.pipelines.registration.Feature]:
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
        pc = pc.voxel_down_sample(voxel_m)
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel_m, max_nn=30))
        f = reg.compute_fpfh_feature(pc, o3d.geometry.KDTreeSearchParamHybrid(
            radius=5.0 * voxel_m, max_nn=100))
        return pc, f

    moved = source @ T0[:3, :3].T + T0[:3, 3]
    s, fs = prep(moved)
    t, ft = prep(target)
    opt = reg.FastGlobalRegistrationOption(maximum_correspondence_distance=1.5 * voxel_m)
    r = reg.registration_fgr_based_on_feature_matching(s, t, fs, ft, opt)
    T = project_dof(np.asarray(r.transformation) @ T0, dof)
    return InitResult(T, float(r.fitness), float(r.fitness), 0.0, (0.0, 0.0))
