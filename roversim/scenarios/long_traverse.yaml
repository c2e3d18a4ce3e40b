# A long traverse: the default drive (a Surveyor VII field of irregular 0.1-2 m rocks, 10 %
# prescribed wheel slip, local maps at 70 % overlap, the default registration) over 200 m of
# odometry, heading +x along a 240 m x 40 m field. The main job registers and fuses each map as
# it is captured and keeps the points of only the latest maps, so its memory grows with the
# area covered, not with the number of maps.
# Run: roversim run long_traverse --out out/long   (docs/results.md, "Long traverses")
name: long_traverse
seed: 0
terrain:
  site: surveyor_vii
  area_m: [240.0, 40.0]
  min_diameter_m: 0.1
  max_diameter_m: 2.0
  shapes: [irregular]
world:
  gravity_body: moon
drive:
  distance_m: 200.0
  start_yaw_deg: 0.0
slip:
  model: constant
  ratio: 0.1
localmap:
  target_overlap: 0.7
registration:
  method: overlap_icp
  inner: point_to_point
  initializer: none
  obstacles:
    min_height_m: 0.05
