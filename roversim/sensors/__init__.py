"""Ray-cast stereo-like depth camera: camera model, Embree and PyBullet backends, stereo errors.

Typical use::

    cam = DepthCamera.from_config(scen.camera, world)      # Embree by default, built once
    frame = cam.render(T_world_base, rng)                  # DepthFrame: depth (H, W), NaN = none
    pts = frame.points_base()                              # (N, 3) in the rover's base frame

Conventions (base x forward / z up; optical x right, y down, z forward; depth = z along the
left camera's optical axis) are in ``roversim.sensors.camera``.
"""

from roversim.sensors.camera import CameraModel, View, depth_to_points, mast_transform
from roversim.sensors.depth import DepthCamera, DepthFrame
from roversim.sensors.stereo import PointSigma, StereoNoise, depth_sigma, measure_depth

__all__ = ["CameraModel", "PointSigma", "DepthCamera", "DepthFrame", "StereoNoise", "depth_sigma",
           "View", "depth_to_points", "mast_transform", "measure_depth"]
