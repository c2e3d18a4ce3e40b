# Registration beyond the default terrain: the condition matrix. Known-transform pairs of real
# local maps (mast stereo camera, stereo noise) on sites from sparse to rocky, flat and rolling
# ground, craters, lower overlap and single rock shapes, the rover tilted by the ground under its
# wheels; the pipeline's default registration on each, with its confidence verdict.
# 18 conditions x 40 stations x 2 initial errors = 1,440 registrations (5 min on 2 cores).
# The seeds (seed: 9413) are held out: the methods, the verdict's thresholds, the target-view
# default and the 4 cm obstacle threshold were chosen on other fields and drives
# (docs/registration.md, "Beyond the default terrain"; the earlier held-out seeds 31337 and 6173
# were seen before the last choices).
name: registration_matrix
seed: 9413
terrain:
  site: surveyor_vii
  area_m: [30.0, 30.0]      # stations lie within the central 10 m x 10 m (10 m margin)
  shapes: [irregular]
study:
  kind: registration
  dims: 3d
  terrains: 40
  stations_per_terrain: 1
  errors_per_station: 2
  shapes: [irregular]
  methods: [default]
  yaw_errors_deg: [-30, -20, -10, 0, 10, 20, 30]
  translation_error_m: 0.5
  overlap: 0.7
  attitude: terrain
  raw_maps: true            # register() thins and filters the captured maps, as a drive does
  conditions:
    - {name: sv7_flat, terrain: {site: surveyor_vii}}
    - {name: sv7_fbm3, terrain: {site: surveyor_vii, ground: {type: fbm, rms_slope_deg: 3.0}}}
    - {name: sv7_fbm8, terrain: {site: surveyor_vii, ground: {type: fbm, rms_slope_deg: 8.0}}}
    - {name: sv7_craters, terrain: {site: surveyor_vii, ground: {type: fbm, rms_slope_deg: 3.0}, craters: {enabled: true}}}
    - {name: change3_flat, terrain: {site: change3}}
    - {name: change3_fbm8, terrain: {site: change3, ground: {type: fbm, rms_slope_deg: 8.0}}}
    - {name: synthhigh_flat, terrain: {site: synthterrain_high}}
    - {name: synthhigh_fbm8, terrain: {site: synthterrain_high, ground: {type: fbm, rms_slope_deg: 8.0}}}
    - {name: sv3_flat, terrain: {site: surveyor_iii}}
    - {name: sv3_fbm8, terrain: {site: surveyor_iii, ground: {type: fbm, rms_slope_deg: 8.0}}}
    # the sparse plains with the site's law from 3 cm instead of 10 cm (the Surveyor counts hold
    # from millimetres; a rock under the 4 cm obstacle threshold's height cannot stand out of it)
    - {name: sv3_flat_from3cm, terrain: {site: surveyor_iii, min_diameter_m: 0.03}}
    - {name: change3_flat_from3cm, terrain: {site: change3, min_diameter_m: 0.03}}
    - {name: synthlow_flat, terrain: {site: synthterrain_low}}
    - {name: sv7_flat_o50, terrain: {site: surveyor_vii}, overlap: 0.5}
    - {name: sv7_fbm8_o50, terrain: {site: surveyor_vii, ground: {type: fbm, rms_slope_deg: 8.0}}, overlap: 0.5}
    - {name: sv7_flat_o30, terrain: {site: surveyor_vii}, overlap: 0.3}
    - {name: sv7_cylinder, terrain: {site: surveyor_vii, shapes: [cylinder]}}
    - {name: sv7_prism3, terrain: {site: surveyor_vii, shapes: [prism3]}}
