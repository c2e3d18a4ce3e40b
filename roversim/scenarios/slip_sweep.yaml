# Slip sweep: constant wheel slip 0 to 0.5, 20 seeds per value, a 10 m straight drive
# (odometry distance) over a Surveyor VII field of irregular rocks, local maps at 70 % overlap,
# each registered onto the previous one; odometry only ("none") against registration
# ("default": the registration section below) on the same drives.
# Run: roversim sweep scenarios/slip_sweep.yaml --out out/slip_sweep   (docs/traversal_sweeps.md)
name: slip_sweep
seed: 8
terrain:
  site: surveyor_vii
  min_diameter_m: 0.1
  max_diameter_m: 2.0
  shapes: [irregular]
world:
  gravity_body: moon
slip:
  model: constant
# the planner does not know the terrain's slip: it spaces stations for 10 % (loose regolith),
# so at higher slip the maps overlap more than 70 %
localmap:
  target_overlap: 0.7
  planning_slip: 0.1
# rock points only; registration starts from odometry scaled by an online slip estimate
# (the planner's 10 %, then what each accepted registration measured) and is gated by the
# slip it implies (roversim.mapping.pipeline): raw odometry is 0.4-0.6 m off per station at
# 30-50 % slip, outside the ICP's basin and the 0.3 m gate
mapping:
  slip_prior: online
registration:
  method: overlap_icp
  inner: point_to_point
  initializer: grid
  grid:
    candidates: 1          # as measured (docs/traversal_sweeps.md)
  obstacles:
    min_height_m: 0.05
study:
  kind: traversal
traversal_study:
  axes:
    slip.ratio: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  seeds: 20
  methods: [none, default]
  distance_m: 10.0
  strip_width_m: 14.0
