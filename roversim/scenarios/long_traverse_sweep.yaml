# Long traverses, pairwise against scan-to-map: the default drive (Surveyor VII, irregular
# 0.1-2 m rocks, 10 % prescribed slip, local maps at 70 % overlap, the default registration)
# over 200 m of odometry, 12 seeds (a seed whose field holds no 200 m corridor free of rocks
# above the clearance is recorded as an error); odometry only ("none"), each map registered onto the
# previous one ("default") and onto the last three maps placed by their corrected poses
# ("default@window", mapping.window_maps) on the same drives.
# Run: roversim sweep long_traverse_sweep --out out/long_sweep   (docs/results.md)
name: long_traverse_sweep
seed: 21
terrain:
  site: surveyor_vii
  min_diameter_m: 0.1
  max_diameter_m: 2.0
  shapes: [irregular]
world:
  gravity_body: moon
slip:
  model: constant
localmap:
  target_overlap: 0.7
registration:
  method: overlap_icp
  inner: point_to_point
  initializer: none
  obstacles:
    min_height_m: 0.05
mapping:
  window_maps: 3
study:
  kind: traversal
traversal_study:
  axes:
    slip.ratio: [0.1]
  seeds: 12
  methods: [none, default, default@window]
  distance_m: 200.0
  strip_width_m: 100.0    # room to find a 200 m corridor free of rocks above the clearance
