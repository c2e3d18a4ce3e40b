"""Top-down RGB picture of an episode: field, rocks, goal, true and believed paths, the rover.

Pure numpy rasterization (no matplotlib, so ``render()`` costs a few milliseconds): the field
and its rocks are drawn once per field (a rock is a disc of its diameter, darker the higher it
stands above the ground; rocks above the task's clearance height are brown), then each frame
copies that background and draws the goal (green disc of the goal radius), the true path
(blue), the believed path (orange), and the rover's footprint at its true pose (red, with a
white mark at the front). North (+y) is up, +x to the right.
"""

from __future__ import annotations

import math

import numpy as np

from roversim.rover.start import exposed_height

GROUND = np.array([205, 200, 190], np.uint8)
ROCK_LOW = np.array([150, 145, 140], np.float32)
ROCK_HIGH = np.array([60, 55, 50], np.float32)
ROCK_TALL = np.array([120, 70, 35], np.uint8)
GOAL = np.array([40, 170, 60], np.uint8)
TRUE_PATH = np.array([30, 90, 220], np.uint8)
EST_PATH = np.array([240, 140, 20], np.uint8)
ROVER = np.array([215, 30, 30], np.uint8)
FRONT = np.array([255, 255, 255], np.uint8)


class TopDownRenderer:
    """Draws one field at ``px_per_m`` pixels per metre."""

    def __init__(self, field, area_m: tuple[float, float], px_per_m: float = 10.0,  # noqa: ANN001
                 tall_m: float = 0.1) -> None:
        self.ppm = float(px_per_m)
        self.ax, self.ay = float(area_m[0]), float(area_m[1])
        self.W = int(math.ceil(self.ax * self.ppm))
        self.H = int(math.ceil(self.ay * self.ppm))
        img = np.empty((self.H, self.W, 3), np.uint8)
        img[:] = GROUND
        if len(field):
            h = exposed_height(field)
            for x, y, d, hh in zip(field.x, field.y, field.diameter, h):
                if hh > tall_m:
                    color = ROCK_TALL
                else:
                    t = float(np.clip(hh / tall_m, 0.0, 1.0))
                    color = ((1 - t) * ROCK_LOW + t * ROCK_HIGH).astype(np.uint8)
                self._disc(img, x, y, max(0.5 * d, 0.5 / self.ppm), color)
        self.background = img

    def px(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Column and row (floats) of world points."""
        return np.asarray(x) * self.ppm, (self.ay - np.asarray(y)) * self.ppm

    def _disc(self, img: np.ndarray, x: float, y: float, r: float, color: np.ndarray) -> None:
        c, rr = self.px(x, y)
        rp = r * self.ppm
        c0, c1 = max(int(c - rp), 0), min(int(c + rp) + 2, self.W)
        r0, r1 = max(int(rr - rp), 0), min(int(rr + rp) + 2, self.H)
        if c0 >= c1 or r0 >= r1:
            return
        C, R = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
        m = (C - c) ** 2 + (R - rr) ** 2 <= rp * rp
        img[r0:r1, c0:c1][m] = color

    def _polyline(self, img: np.ndarray, xy: np.ndarray, color: np.ndarray) -> None:
        if len(xy) < 2:
            return
        c, r = self.px(xy[:, 0], xy[:, 1])
        seg = np.hypot(np.diff(c), np.diff(r))
        n = np.maximum(np.ceil(seg * 2).astype(int), 1)
        t = np.concatenate([np.arange(k) / k for k in n])
        i = np.repeat(np.arange(len(n)), n)
        cc = c[i] + t * (c[i + 1] - c[i])
        rr = r[i] + t * (r[i + 1] - r[i])
        for dc, dr in ((0, 0), (1, 0), (0, 1)):
            ci = (cc + dc).astype(int)
            ri = (rr + dr).astype(int)
            ok = (ci >= 0) & (ci < self.W) & (ri >= 0) & (ri < self.H)
            img[ri[ok], ci[ok]] = color

    def _rover(self, img: np.ndarray, x: float, y: float, yaw: float,
               half_len: float = 0.7, half_wid: float = 0.58) -> None:
        c, r = self.px(x, y)
        ext = math.hypot(half_len, half_wid) * self.ppm
        c0, c1 = max(int(c - ext), 0), min(int(c + ext) + 2, self.W)
        r0, r1 = max(int(r - ext), 0), min(int(r + ext) + 2, self.H)
        if c0 >= c1 or r0 >= r1:
            return
        C, R = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
        X = (C - c) / self.ppm
        Y = -(R - r) / self.ppm
        cs, sn = math.cos(yaw), math.sin(yaw)
        u = cs * X + sn * Y
        v = -sn * X + cs * Y
        body = (np.abs(u) <= half_len) & (np.abs(v) <= half_wid)
        img[r0:r1, c0:c1][body] = ROVER
        front = body & (u >= half_len - 0.25) & (np.abs(v) <= 0.2)
        img[r0:r1, c0:c1][front] = FRONT

    def draw(self, goal_xy: tuple[float, float], goal_radius_m: float, true_path: np.ndarray,
             est_path: np.ndarray, rover_xy_yaw: tuple[float, float, float]) -> np.ndarray:
        """A fresh (H, W, 3) uint8 image."""
        img = self.background.copy()
        self._disc(img, goal_xy[0], goal_xy[1], goal_radius_m, GOAL)
        self._polyline(img, np.asarray(est_path, float), EST_PATH)
        self._polyline(img, np.asarray(true_path, float), TRUE_PATH)
        self._rover(img, *rover_xy_yaw)
        return img
