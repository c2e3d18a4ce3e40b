# The study's 3D shape experiment (Takeuchi, section 3, Figs. 5-6): N-gonal prisms from the
# triangle up to the cylinder, 50 terrains x 50 initial errors = 2,500 registrations per shape,
# each started from the true alignment plus the drawn error. Success: final error within 5 cm.
# Irregular rocks are added as a further shape (the study's open question).
name: study_3d_shapes
seed: 3
terrain:
  site: surveyor_vii
  area_m: [100.0, 100.0]
study:
  kind: registration
  dims: 3d
  terrains: 50
  stations_per_terrain: 1
  errors_per_station: 50
  shapes: [prism3, prism4, prism5, prism6, prism8, cylinder, irregular]
  methods: [study, gicp]    # the study's method, and small_gicp's GICP on the same trials
  obstacle_min_height_m: 0.05
  map_voxel_m: 0.05
  yaw_errors_deg: [-30, -20, -10, 0, 10, 20, 30]
  translation_error_m: 0.5
  overlap: 0.7
  units_note: >-
    The study writes the translation error as "-50 to 50 [m]"; against its 5 cm success
    threshold and the +/-70 cm of its section 4 the unit is read as centimetres: uniform in
    [-0.50, 0.50] m on each horizontal axis (the study's x and z, our x and y, z up). Yaw:
    -30..30 degrees in 10-degree steps. Local maps are read as obstacle maps, as in
    study_table1.yaml (the points more than 5 cm above the local ground, one per 5 cm voxel).
