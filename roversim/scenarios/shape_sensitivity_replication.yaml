# A replication of scenarios/shape_sensitivity.yaml on new seeds: the base reading and the four
# conditions whose cylinder-minus-prism interval excluded zero there (one rock in view, rocks of
# 0.5 m and more, tall rocks, a 4 m range), every other key the same. 5 conditions x 4 shapes x
# 50 stations x 20 initial errors = 20,000 registrations. Seed 2718 was drawn after the first
# study had run and nothing was chosen on it.
name: shape_sensitivity_replication
seed: 2718
terrain:
  site: surveyor_vii
  area_m: [30.0, 30.0]      # stations lie within the central 10 m x 10 m (10 m margin)
study:
  kind: registration
  dims: 3d
  terrains: 50
  stations_per_terrain: 1
  errors_per_station: 20
  shapes: [cylinder, prism3, prism4, irregular]
  compare_shapes: [cylinder, prism3]
  methods: [study]
  obstacle_min_height_m: 0.05
  map_voxel_m: 0.05
  yaw_errors_deg: [-30, -20, -10, 0, 10, 20, 30]
  translation_error_m: 0.7
  overlap: 0.7
  reference_rates: {cylinder: 0.104, prism3: 0.533}
  conditions:
    - {name: table1}
    - {name: in_view_1, terrain: {min_diameter_m: 0.3}, study: {rocks_in_view: 1}}
    - {name: dmin_0.5, terrain: {min_diameter_m: 0.5}}
    - {name: tall_rocks, terrain: {height_ratio_mean: 1.0, height_ratio_std: 0.1, height_ratio_min: 0.8, height_ratio_max: 1.2}}
    - {name: range_4m, camera: {max_range_m: 4.0}}
  units_note: >-
    As scenarios/study_table1.yaml: translation uniform in [-0.70, 0.70] m per horizontal axis,
    yaw from -30..30 deg in 10-degree steps, obstacle maps. Conditions change the keys they name.
