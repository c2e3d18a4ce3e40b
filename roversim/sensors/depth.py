"""The mast-mounted stereo-like depth camera: one frame = ray cast + stereo error model.

A frame (see ``roversim.sensors.camera`` for frames and conventions):

1. cast one ray per pixel of the **left** camera through the backend (Embree or PyBullet),
   up to ``CAST_MARGIN * max_range_m`` of depth; the exact depth ``true_depth`` is kept;
2. measure the depth with the stereo error model (``roversim.sensors.stereo``): disparity
   noise and quantization, or exact depth when noise is off;
3. keep only depths in the matcher's window ``[min_range_m, max_range_m]``;
4. **left-right check**: the point must also be seen by the right camera, i.e. project inside
   its image and have a clear line of sight from it (segment test, shortened by
   ``OCCLUSION_REL_EPS`` of its length, 0.25 mm at 0.5 m, 5 mm at 10 m, far above
   float32 rounding); a point only the left camera sees has no depth (NaN). The compiled
   passes cast only the lines of sight that the rocks' bounding boxes cannot prove clear
   (``roversim.sensors.clear_sight``), with the same answers.

The rover's own body never occludes: Embree casts against ``world.scene``, which holds only
the ground and the rocks; the PyBullet backend skips hits on ``ignore_bodies``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

import numpy as np

from roversim.arrays import scale_rows, subtract_from_rows
from roversim.errors import ConfigError
from roversim.geometry import rigid_pose
from roversim.sensors.camera import CameraModel, View, depth_to_points
from roversim.sensors.clear_sight import PLANE_MARGIN_M, RockBoxes, corner_norm, grid_cell_px, nearest_boxes
from roversim.sensors.frame_compiled import count_finite, grid_ray_rows, measure, sight_lines
from roversim.sensors.stereo import StereoNoise, in_window, measure_depth
from roversim.threads import beside, two_threads

if TYPE_CHECKING:
    from roversim.config import CameraConfig
    from roversim.sensors.bullet import BulletCaster
    from roversim.sensors.embree import EmbreeCaster
    from roversim.world import World

# per world caster (one per world): the rock boxes of its scene, built once
_WORLD_BOXES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
CAST_MARGIN = 1.25  # rays reach 25 % past max_range so that noise can bring points into range
OCCLUSION_REL_EPS = 5e-4  # the right camera's line of sight stops 0.05 % short of the point


@dataclass
class DepthFrame:
    """One depth image of the left camera.

    ``depth``: measured depth z along the optical axis (metres), NaN = no data.
    ``true_depth``: exact depth (float32) of the first surface on each pixel's ray within the
    cast (NaN = none), before range window, left-right check and noise: for evaluation only.
    ``left_only``: the left camera sees a surface in range but the right one cannot see it.
    ``face``: scene triangle hit per pixel (-1 none or unknown: the PyBullet backend reports
    bodies, not triangles); ``owner`` maps it to the rock index, -1 ground, -2 nothing.
    """

    depth: np.ndarray
    true_depth: np.ndarray
    left_only: np.ndarray
    face: np.ndarray
    face_owner: np.ndarray | None
    T_world_base: np.ndarray
    model: CameraModel
    T_base_cam: np.ndarray  # the mount at capture (a stabilized head moves with the attitude)

    def view(self, T_frame_base: np.ndarray | None = None) -> View:
        """What this frame could have measured, in the frame ``T_frame_base`` maps the base
        frame to (default: the base frame)."""
        T = self.T_base_cam if T_frame_base is None else np.asarray(T_frame_base) @ self.T_base_cam
        return View.of(self.model, T)

    @property
    def owner(self) -> np.ndarray | None:
        """Rock index hit per pixel (H, W), -1 ground, -2 nothing; None without face owners."""
        if self.face_owner is None:
            return None
        own = np.full(self.face.shape, -2, np.int64)
        hit = self.face >= 0
        own[hit] = np.asarray(self.face_owner)[self.face[hit]]
        return own

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.depth)

    @property
    def T_world_cam(self) -> np.ndarray:
        return self.T_world_base @ self.T_base_cam

    def range_m(self) -> np.ndarray:
        """Measured range along each pixel's ray (H, W), NaN = no data."""
        norm = np.linalg.norm(self.model.pixel_dirs(), axis=1).reshape(self.depth.shape)
        return self.depth * norm

    def points_cam(self) -> np.ndarray:
        """(N, 3) points in the left camera's optical frame, one per valid pixel (row-major)."""
        return depth_to_points(self.depth, self.model)[0]

    def points_base(self) -> np.ndarray:
        """(N, 3) points in the rover's base frame at capture, one per valid pixel."""
        return self.model.points_in(self.depth, self.T_base_cam)


class DepthCamera:
    """A stereo depth camera bound to a ray-casting backend over a world's geometry."""

    def __init__(self, model: CameraModel, caster: EmbreeCaster | BulletCaster,
                 noise: StereoNoise | None = None, face_owner: np.ndarray | None = None,
                 *, compiled: bool = True, rock_boxes: RockBoxes | None = None) -> None:
        self.model = model
        self.caster = caster
        self.noise = noise
        self.face_owner = face_owner
        # float32 casts (Embree) by the compiled per-pixel passes; False: the NumPy
        # formulation throughout, the reference the tests compare them with
        self.compiled = bool(compiled)
        # the scene's rock boxes over a level ground: the compiled passes cast only the lines
        # of sight these cannot prove clear (roversim.sensors.clear_sight); None: all
        self.rock_boxes = rock_boxes
        # the proof's per-camera constants: grid cell (pixels), kappa, a line of sight's reach
        self._cell = grid_cell_px(model.width)
        self._kappa = corner_norm(model.f_px, model.cx, model.cy, model.width, model.height)
        self._reach = CAST_MARGIN * model.max_range_m * self._kappa + model.baseline_m + 1.0
        self._near = np.empty((-(-model.height // self._cell), -(-model.width // self._cell)),
                              np.float32)

    @classmethod
    def from_config(cls, cfg: CameraConfig, world: World | None = None, *, scene: tuple | None = None,
                    backend: str | None = None, ignore_bodies: Iterable[int] = (),
                    noise: bool | None = None, threads: int = 0) -> "DepthCamera":
        """A camera for a ``CameraConfig`` over ``world`` (or a bare ``scene=(V, F, owner)``).

        ``backend`` and ``noise`` override the config. The Embree backend reuses the world's
        caster (built once per world); ``threads`` > 0 sets how many threads that caster
        casts on, for every camera of the world (0: leave it); ``ignore_bodies`` is for the
        PyBullet backend (the rover).
        """

        model = CameraModel.from_config(cfg)
        backend = cfg.backend if backend is None else backend
        use_noise = cfg.noise if noise is None else noise
        nz = StereoNoise(cfg.sigma_disparity_px, cfg.disparity_step_px) if use_noise else None
        if backend == "embree":
            # each backend loads its own library (Open3D / PyBullet) only when chosen
            from roversim.sensors.embree import EmbreeCaster, caster_for_world

            if scene is not None:
                caster, owner = EmbreeCaster(scene[0], scene[1]), scene[2]
                if owner is not None and len(owner) != len(scene[1]):
                    raise ValueError(f"the scene's owner must give one entry per face "
                                     f"({len(scene[1])}), got {len(owner)}")
                boxes = RockBoxes.of_scene(*scene)
            elif world is not None:
                caster, owner = caster_for_world(world), world.scene[2]
                if caster not in _WORLD_BOXES:
                    _WORLD_BOXES[caster] = RockBoxes.of_scene(*world.scene)
                boxes = _WORLD_BOXES[caster]
            else:
                raise ValueError("the embree backend needs a world or a scene")
            if threads > 0:
                caster.nthreads = int(threads)
            return cls(model, caster, nz, owner, rock_boxes=boxes)
        if backend == "bullet":
            from roversim.sensors.bullet import BulletCaster

            if world is None:
                raise ValueError("the bullet backend needs a PyBullet world")
            return cls(model, BulletCaster(world, ignore_bodies), nz, None)
        raise ConfigError("unknown backend", key="camera.backend", value=backend,
                          allowed="embree, bullet")

    def render(self, T_world_base: np.ndarray, rng: np.random.Generator | None = None,
               T_world_base_believed: np.ndarray | None = None, pan_rad: float = 0.0) -> DepthFrame:
        """One frame with the rover's base at ``T_world_base`` (4x4); ``rng`` draws the noise.

        A stabilized head is pointed from the attitude of ``T_world_base_believed`` (what the
        rover believes, e.g. its odometry pose), by default the true pose; ``pan_rad`` pans the
        mast head left of the heading (``CameraModel.mount``).

        The pair is rectified: a left pixel (u, v) at depth z appears in the right image at
        (u - f B / z, v), so the right camera sees it only if ``u - f B / z >= 0`` and its line
        of sight to the surface point is clear.
        """
        m = self.model
        T_wb = rigid_pose(T_world_base, "T_world_base")
        if self.noise is not None and not isinstance(rng, np.random.Generator):
            raise ValueError("stereo noise is on: pass a numpy Generator (rng)")
        T_bc = m.mount((T_wb if T_world_base_believed is None else
                        rigid_pose(T_world_base_believed, "T_world_base_believed"))[:3, :3],
                       float(pan_rad))
        T_wc = T_wb @ T_bc
        R, C = T_wc[:3, :3], T_wc[:3, 3]
        if self.compiled and hasattr(self.caster, "ray_buffer"):
            z_true, face, z_meas, left_only = self._frame_in_buffers(R, C, rng)
        else:
            n = m.width * m.height
            buffer = getattr(self.caster, "direction_buffer", None)  # Embree: rays built in place
            dirs = m.dirs_in32(R, None if buffer is None else buffer(n, 0))
            z_true, face = self.caster.cast(C, dirs, CAST_MARGIN * m.max_range_m)
            z_meas, left_only = self._measure_numpy(z_true, dirs, R, C, rng)
        shape = (m.height, m.width)
        return DepthFrame(z_meas.reshape(shape), z_true.reshape(shape),
                          left_only.reshape(shape), face.reshape(shape), self.face_owner,
                          T_wb.copy(), m, T_bc.copy())

    def _measure_numpy(self, z_true: np.ndarray, dirs: np.ndarray, R: np.ndarray, C: np.ndarray,
                       rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`render`'s left-right check, stereo error model and window in NumPy: the
        measured depth (NaN = none) and the left-only mask, per pixel."""
        m = self.model
        hit = np.isfinite(z_true)
        # left-right check on the true surface point: inside the right image, u - f B / z >= 0
        # (NaN compares False) ...
        seen = m.u_left32() * z_true >= np.float32(m.f_px * m.baseline_m)
        # ... and a clear line of sight from the right camera, stopping just short of the point
        idx = np.flatnonzero(seen)
        los = np.take(dirs, idx, axis=0)  # np.take: much faster than fancy indexing here
        scale_rows(los, np.take(z_true, idx))
        subtract_from_rows(los, (R[:, 0] * m.baseline_m).astype(np.float32))  # P - C_right
        blocked = self.caster.occluded_dirs(C + R[:, 0] * m.baseline_m, los, 1.0 - OCCLUSION_REL_EPS)
        seen[idx[blocked]] = False
        # measurement and the matcher's window
        z_meas = np.full(len(z_true), np.nan)
        z_meas[hit] = measure_depth(z_true[hit], m.f_px, m.baseline_m, self.noise, rng)
        ok = seen & in_window(z_meas, m.min_range_m, m.max_range_m)
        z_meas[~ok] = np.nan
        left_only = hit & ~seen & in_window(z_true, m.min_range_m, m.max_range_m)
        return z_meas, left_only

    def _frame_in_buffers(self, R: np.ndarray, C: np.ndarray, rng: np.random.Generator | None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`render`'s cast and :meth:`_measure_numpy` by the compiled per-pixel passes
        (:mod:`roversim.sensors.frame_compiled`; the same results), the rays of both casts
        written with their origins straight into the Embree caster's ray buffers (one pass
        each, no copy): true depth, faces, measured depth and the left-only mask, per pixel."""
        m, noise, caster = self.model, self.noise, self.caster
        n, H, W = m.width * m.height, m.height, m.width
        two = two_threads(n, caster.nthreads)
        half = H // 2 if two else H  # the first rows on this thread, the rest beside it
        d = m.pixel_dirs32()
        col, row, R32 = d[:W, 0], d[::W, 1], np.asarray(R, np.float32)
        rays = (col, row, R32, caster.local(C), caster.ray_buffer(n, 0))
        rest = beside(grid_ray_rows, *rays, half, H) if two else None
        grid_ray_rows(*rays, 0, half)
        if rest is not None:
            rest.result()
        z_true, face = caster.cast_buffer(n, CAST_MARGIN * m.max_range_m, slot=0)
        # the noise's deviates (one per hit, drawn as the NumPy formulation draws them), drawn
        # beside the right camera's lines of sight when there are two threads
        draw = beside(rng.standard_normal, count_finite(z_true)) if two and noise is not None else None
        offset = (R[:, 0] * m.baseline_m).astype(np.float32)
        C_right = C + R[:, 0] * m.baseline_m
        origin = caster.local(C_right)
        near, cell, plane = self._clear_sight(R, C_right, float(origin[2]))
        seen = np.empty(n, np.uint8)
        k, hits, k_half, h_half = sight_lines(z_true, col, row, R32, m.u_left32()[:W],
                                              np.float32(m.f_px * m.baseline_m), offset,
                                              origin, seen, caster.ray_buffer(n, 1), half * W,
                                              near, cell, plane, 1.0 - OCCLUSION_REL_EPS)
        if noise is None:
            deviates = np.zeros(0)
        else:
            deviates = draw.result() if draw is not None else rng.standard_normal(hits)
        blocked = np.ascontiguousarray(caster.occluded_buffer(k, 1.0 - OCCLUSION_REL_EPS, slot=1),
                                       bool)
        z_meas, left_only = np.empty(n), np.empty(n, bool)
        lo, hi = m.min_range_m, m.max_range_m
        model = (z_true, seen, blocked, deviates, noise is not None, m.f_px * m.baseline_m,
                 0.0 if noise is None else noise.sigma_px, 0.0 if noise is None else noise.step_px,
                 np.float32(lo), np.float32(hi), lo, hi, z_meas, left_only)
        rest = beside(measure, *model, half * W, n, k_half, h_half) if two else None
        measure(*model, 0, half * W, 0, 0)
        if rest is not None:
            rest.result()
        return z_true, face, z_meas, left_only

    def _clear_sight(self, R: np.ndarray, C_right: np.ndarray, origin_z: float
                     ) -> tuple[np.ndarray, int, float]:
        """What :func:`sight_lines` needs to prove lines of sight clear from the right camera
        at ``C_right`` (world; ``origin_z`` its height in the caster's frame): the grid of
        nearest rock boxes, its cell in pixels and the ground plane's height a segment's end
        must stay above (caster's frame); a grid of zeros and an infinite plane prove
        nothing."""
        m, boxes = self.model, self.rock_boxes
        plane = (np.inf if boxes is None else
                 boxes.plane_z - float(self.caster.offset[2]) + PLANE_MARGIN_M)
        if origin_z <= plane + PLANE_MARGIN_M:   # no boxes, or the camera at the ground
            return np.zeros((1, 1), np.float32), m.width + m.height, np.inf
        nearest_boxes(boxes.lo, boxes.hi, np.asarray(C_right, float), np.ascontiguousarray(R.T),
                      m.f_px, m.cx, m.cy, m.width, m.height, self._kappa, self._reach,
                      self._cell, self._near)
        return self._near, self._cell, plane
