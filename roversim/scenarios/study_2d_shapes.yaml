# The study's 2D shape experiment (Takeuchi, section 3, Figs. 3-4): N-gons from the triangle up
# to the circle, 50 terrains x 50 initial errors = 2,500 registrations per shape. 2D studies use
# a planar range scan (a 360-degree horizontal fan of rays at scan_height_m above the base) and
# the 2D (x, y, yaw) registration. Irregular rocks (their section at the scan height) are added.
name: study_2d_shapes
seed: 2
terrain:
  site: surveyor_vii
  area_m: [100.0, 100.0]
  # 2D obstacles must reach the scan plane: no burial, heights >= 0.3 D
  burial_max_fraction: 0.0
  height_ratio_min: 0.3
study:
  kind: registration
  dims: 2d
  terrains: 50
  stations_per_terrain: 1
  errors_per_station: 50
  shapes: [prism3, prism4, prism5, prism6, prism8, cylinder, irregular]
  methods: [study, trimmed_icp]   # the study's method, and Trimmed ICP on the same trials
  yaw_errors_deg: [-30, -20, -10, 0, 10, 20, 30]
  translation_error_m: 0.5
  overlap: 0.7
  scan_height_m: 0.05
  scan_rays: 1440
  scan_max_range_m: 10.0
  units_note: >-
    Translation "-50 to 50 [m]" read as centimetres: uniform in [-0.50, 0.50] m per axis.
    Yaw -30..30 degrees in 10-degree steps.
