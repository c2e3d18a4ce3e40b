# Registration beyond the default terrain, on local maps from a mast pan: the condition matrix
# of registration_matrix.yaml (the same sites, grounds, overlaps, attitude and shapes) with each
# local map made of five stereo frames panned -72, -36, 0, +36 and +72 degrees from the heading,
# a 189 deg fan of a mast panorama (camera.pan_deg), four times the ground one
# frame overlaps. On the sparse level plains (Surveyor III, Chang'e-3) one frame's maps share
# fewer than two rocks in most pairs, which leaves the heading unobservable whatever the method
# (docs/registration.md, "Local maps from a mast pan").
# 18 conditions x 40 stations x 2 initial errors = 1,440 registrations (about 19 min on 2 cores).
# The seed (seed: 6607) is held out: nothing was chosen on it. The fan was chosen on seed 4242
# (tuning) after a three-frame fan, [-36, 0, 36], fell short on level Chang'e-3 at seed 5821.
name: registration_matrix_pan
seed: 6607
camera:
  pan_deg: [-72.0, -36.0, 0.0, 36.0, 72.0]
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
