# Localization-error sweep: yaw-gyro bias x drive-encoder scale error, 8 seeds per
# combination, the slip sweep's 10 m drive at 10 % constant slip; odometry only ("none")
# against registration ("default") on the same drives. Gyro bias 0 to 5e-4 rad/s (0 to
# 100 deg/h: from a tactical-grade IMU, about 1 deg/h [E], to a poor MEMS gyro); encoder scale
# error -5 % to +5 %.
# Run: roversim sweep scenarios/localization_sweep.yaml --out out/localization_sweep
name: localization_sweep
seed: 9
terrain:
  site: surveyor_vii
  min_diameter_m: 0.1
  max_diameter_m: 2.0
  shapes: [irregular]
world:
  gravity_body: moon
slip:
  model: constant
  ratio: 0.1
odometry:
  heading_source: gyro
localmap:
  target_overlap: 0.7
  planning_slip: 0.1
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
    odometry.gyro_bias_rad_s: [0.0, 2.0e-4, 5.0e-4]
    odometry.encoder_scale_error: [-0.05, 0.0, 0.05]
  seeds: 8
  methods: [none, default]
  distance_m: 10.0
  strip_width_m: 14.0
