# The default scenario: a Surveyor VII rock field (the rockiest lunar site measured, Tycho
# ejecta), 100 m x 100 m as in the study, irregular rocks of 0.1-2 m on flat ground.
name: default
seed: 0
terrain:
  site: surveyor_vii
  area_m: [100.0, 100.0]
  min_diameter_m: 0.1
  max_diameter_m: 2.0
  shapes: [irregular]
world:
  gravity_body: moon
# the main job (`roversim run`): a straight drive of 30 m with 10 % wheel slip, local maps
# every station at 70 % overlap, registered as set below
drive:
  distance_m: 30.0
slip:
  model: constant
  ratio: 0.1
localmap:
  target_overlap: 0.7
# registration of consecutive local maps: the study's iterative overlap estimation with
# point-to-point steps, started from odometry, on the rock points only (5 cm above the local
# ground; the registration default since is 4 cm, this run keeps the 5 cm it was measured with);
# see docs/results.md, "Registration on the default drive", for the measured alternatives
registration:
  method: overlap_icp
  inner: point_to_point
  initializer: none
  obstacles:
    min_height_m: 0.05
