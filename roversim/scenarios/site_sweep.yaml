# The mapping pipeline across sites, from rockless to rocky: 20 m drives on level ground at
# 10 % prescribed slip, local maps at 70 % overlap, the package's default registration
# (overlap ICP from a grid initialiser, with its confidence verdict), 8 seeds per site;
# odometry only ("none"), each map registered onto the previous one ("default") and onto the
# last three maps placed by their corrected poses ("default@window") on the same drives. It
# asks what the registration's pairs can only half answer (docs/registration.md): on the sparse
# plains, does the pipeline still beat odometry, and is it never worse where there is nothing
# to register on?
# Run: roversim sweep site_sweep --out out/site_sweep   (docs/traversal_sweeps.md)
name: site_sweep
seed: 4242
terrain:
  min_diameter_m: 0.1
  max_diameter_m: 2.0
  shapes: [irregular]
world:
  gravity_body: moon
slip:
  model: constant
  ratio: 0.1
localmap:
  target_overlap: 0.7
mapping:
  window_maps: 3
study:
  kind: traversal
traversal_study:
  axes:
    terrain.site: [synthterrain_low, surveyor_iii, change3, surveyor_vii, synthterrain_high]
  seeds: 8
  methods: [none, default, default@window]
  distance_m: 20.0
  strip_width_m: 14.0
