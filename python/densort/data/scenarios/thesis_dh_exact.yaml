# Scenario "thesis_dh_exact": the dissertation's own simulation of open-loop
# computed torque (§3.2, Figs. 3.2-3.5): the arm AND the controller's model are
# App. A's DH table (vp6242_thesis_dh.yaml, its toolbox joint variables, so the
# run starts from the printed [1, 1, 1, -91, 1, -91] deg against [0, 0, 0, -90, 0, -90]),
# with the same friction on both sides ("Robot" and "RNE" blocks of Fig. 3.1 from
# App. A); no joint limits (vp6242_thesis_dh_free_drive.yaml: the toolbox enforces
# none); ideal encoders. Fields: see thesis.yaml.
name: thesis_dh_exact
description: App. A's DH model as both the plant and the controller's model; no joint limits; ideal encoders.
plant:
  robot: vp6242_thesis_dh.yaml
  drive: vp6242_thesis_dh_free_drive.yaml
  coulomb_smoothing: 0.02
  substeps: 2
  quantise_encoders: false
model:
  robot: vp6242_thesis_dh.yaml
  drive: vp6242_thesis_dh_free_drive.yaml
  friction: true
estimator:
  cutoff_hz: 0
  order: 2
dt: 0.001
