"""What a pair's scene offers a registration: the rocks both maps see
(roversim.experiments.pairs.rocks_in_both), against rocks placed where the test knows which
camera sees them."""

import dataclasses

import numpy as np

from roversim.config import CameraConfig, TerrainConfig
from roversim.experiments.pairs import make_pair, rocks_in_both
from roversim.terrain.field import field_with_rocks_at


def test_counts_the_rocks_in_both_views_only():
    # stations at (10, 10) and (11.02, 10), heading +x; each camera sees the ground from 1.7 m
    # to 6 m ahead: three rocks 3.4-5 m ahead of the first station lie in both views, one at
    # 6.7 m only the second camera reaches, one 2.1 m ahead of the first is too near the second
    tc = TerrainConfig(area_m=[30.0, 30.0], min_diameter_m=0.3, max_diameter_m=0.4,
                       shapes=["irregular"])
    x = np.array([13.4, 14.2, 15.0, 16.7, 12.1])
    y = np.array([10.8, 9.4, 10.4, 10.0, 10.0])
    field = field_with_rocks_at(tc, 5, x, y)
    assert np.all(field.top - field.ground.height_at(x, y) > 0.05)  # all tall enough
    pair = make_pair(field, CameraConfig(), np.random.default_rng(0), spacing_m=1.02,
                     yaw_error_deg=0.0, offset_m=0.0, station_xy=(10.0, 10.0), heading_rad=0.0)
    assert rocks_in_both(field, pair) == 3
    # each map alone: the three and the one only it sees
    assert rocks_in_both(field, dataclasses.replace(pair, source=pair.target)) == 4
    assert rocks_in_both(field, dataclasses.replace(pair, target=pair.source)) == 4
    # a rock lower than the height a rock counts from is not counted
    assert rocks_in_both(field, pair, min_height_m=0.5) == 0
