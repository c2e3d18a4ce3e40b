# The study's Table 1 (Takeuchi, section 4): cylinder vs triangular prism, 100 random measurement
# stations x 50 random initial errors within +/-70 cm, registered by the study's iterative
# overlap estimation around point-to-point ICP (Besl-McKay). The study reports 520/5000 = 10.4 %
# (cylinder) and 2668/5000 = 53.3 % (triangular prism). Irregular rocks are added as a third
# shape: the study named fractal rocks as its open question.
name: study_table1
seed: 1
terrain:
  site: surveyor_vii
  area_m: [100.0, 100.0]
study:
  kind: registration
  dims: 3d
  terrains: 100            # one random Surveyor VII field per station: 100 stations
  stations_per_terrain: 1
  errors_per_station: 50
  shapes: [cylinder, prism3, irregular]
  methods: [study]          # the study's overlap estimation around point-to-point ICP, exactly
  obstacle_min_height_m: 0.05
  map_voxel_m: 0.05
  yaw_errors_deg: [-30, -20, -10, 0, 10, 20, 30]
  translation_error_m: 0.7
  overlap: 0.7
  reference_rates: {cylinder: 0.104, prism3: 0.533}
  units_note: >-
    Table 1 gives the initial errors only as "within +/-70 cm"; read as a translation uniform
    in [-0.70, 0.70] m on each horizontal axis (the study's x and z, our x and y, z up) and,
    as in its section 3, a yaw error drawn from -30..30 degrees in 10-degree steps. The local
    maps are read as obstacle maps: only the points more than 5 cm above the local ground,
    thinned to one random point per 5 cm voxel. On our full stereo maps (dense flat ground
    included) the study's point-to-point method slides towards footprint coincidence and
    converged in 0/64 trials per shape (measured, 10 cm voxels); the study's own success rates
    (up to 53 %) say its maps did not carry that ground.
