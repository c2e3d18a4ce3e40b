# When does rock shape matter? A sensitivity study of the study's Table 1 (Takeuchi, section 4:
# cylinder 10.4 %, triangular prism 53.3 %). Four shapes - cylinder, triangular prism, square
# prism, irregular - on the same stations and initial errors (paired), crossed with the
# conditions that could make shape matter: rock density and size, rock height, the sensor, the
# map kind, the initial error and the registration method. Each condition changes a few keys of
# the base reading, which is Table 1's (scenarios/study_table1.yaml): Surveyor VII, obstacle
# maps (points more than 5 cm above the local ground, one per 5 cm voxel), the study's iterative
# overlap estimation around point-to-point ICP, yaw -30..30 deg in 10-degree steps and +/-0.7 m.
# The report gives, per condition, every shape's rate under two criteria (5 cm and 0.5 deg;
# 5 cm alone, the study's) and the paired difference cylinder minus prism3 with its interval
# from resampling stations. 19 conditions x 4 shapes x 50 stations x 20 initial errors =
# 76,000 registrations.
name: shape_sensitivity
seed: 1818                # held out: the conditions were set up looking only at seed 18 (one station)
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
    # rocks per station: site density, then a fixed number of rocks where both views overlap
    - {name: sparse_sv3, terrain: {site: surveyor_iii}}
    # (rocks of 0.3 m and up: a 0.1 m rock half buried barely clears the 5 cm obstacle filter)
    - {name: in_view_1, terrain: {min_diameter_m: 0.3}, study: {rocks_in_view: 1}}
    - {name: in_view_3, terrain: {min_diameter_m: 0.3}, study: {rocks_in_view: 3}}
    - {name: in_view_10, terrain: {min_diameter_m: 0.3}, study: {rocks_in_view: 10}}
    # rock size range and height
    - {name: dmin_0.3, terrain: {min_diameter_m: 0.3}}
    - {name: dmin_0.5, terrain: {min_diameter_m: 0.5}}
    - {name: flat_rocks, terrain: {height_ratio_mean: 0.25, height_ratio_std: 0.05, height_ratio_min: 0.15, height_ratio_max: 0.35}}
    - {name: tall_rocks, terrain: {height_ratio_mean: 1.0, height_ratio_std: 0.1, height_ratio_min: 0.8, height_ratio_max: 1.2}}
    # sensor
    - {name: low_res, camera: {width_px: 320, height_px: 240}}
    - {name: range_4m, camera: {max_range_m: 4.0}}
    - {name: noise_off, camera: {noise: false}}
    # map kind: a 2D range scan (rocks reach the 5 cm scan plane; the study's method, and Trimmed
    # ICP, which the 2D shape study found to work there), the 3D full map with the ground
    - {name: scan_2d, terrain: {burial_max_fraction: 0.0, height_ratio_min: 0.3}, study: {dims: 2d, obstacle_min_height_m: 0.0, scan_height_m: 0.05}}
    - {name: scan_2d_trimmed, method: trimmed_icp, terrain: {burial_max_fraction: 0.0, height_ratio_min: 0.3}, study: {dims: 2d, obstacle_min_height_m: 0.0, scan_height_m: 0.05}}
    - {name: full_map, study: {obstacle_min_height_m: 0.0, map_voxel_m: 0.1}}
    # initial error
    - {name: yaw_0, study: {yaw_errors_deg: [0]}}
    - {name: yaw_10, study: {yaw_errors_deg: [-10, 0, 10]}}
    - {name: trans_0.5, study: {translation_error_m: 0.5}}
    # registration: the pipeline's default method, on the maps as captured (it separates the
    # rocks from the ground and thins them itself, as on a drive)
    - {name: default_method, method: default, study: {raw_maps: true, obstacle_min_height_m: 0.0, map_voxel_m: null}}
  units_note: >-
    As scenarios/study_table1.yaml: translation uniform in [-0.70, 0.70] m per horizontal axis,
    yaw from -30..30 deg in 10-degree steps, obstacle maps. Conditions change the keys they name.
