# The reference coupled study of zhang2018_ps.yaml on a converged load schedule: the loads are
# renewed every 0.25 Mc instead of on Zhang et al.'s reference epochs (0, 0.5, 1, 3, ..., 29 Mc),
# and the surface is updated every 0.25 Mc. Under FDK loads the reference epochs are too coarse for
# the coupled arm: on the FDK demo 0.5 Mc load epochs are 8.8 % low against 0.25 Mc, and 0.25 Mc
# is within about 1 % of 0.1 Mc (docs/wear.md, "Error-controlled epochs"). 120 FDK cycles, about
# 10 min of CPU (zhang2018_ps.yaml: 17, under 3 min).
#   cosim run configs/zhang2018_ps_converged.yaml -o out/zhang2018_ps_converged --data-dir ../shared/data
# The reference coupled study (Zhang et al., seed 000): subject PS of the Grand Challenge data
# (5th competition, instrumented LEFT knee, 75 kg), a cruciate-retaining implant (parametric:
# no implant geometry is published for PS), 1 mm insert mesh, coupled and fixed arms to 30 Mc.
# Needs the reference data: --data-dir DIR or COSIM_DATA_DIR (holding kneeloads/).
#   cosim run configs/zhang2018_ps.yaml -o out/zhang2018_ps --data-dir ../shared/data
name: zhang2018_ps_converged
seed: 0

implant:
  source: parametric
  design: cr_conforming
  element_size_m: 0.001
  side: left                   # mirrored to a right knee on input

subject:
  trial_source: grand_challenge
  subject: PS
  trial: ss1
  n_frames: 101

load:
  source: msk                  # musculoskeletal model on the (worn) insert every coupled epoch
  knee: fdk                    # force-dependent kinematics: secondary DOFs respond to the wear

contact:
  law: linear
  elastic_modulus_Pa: 463.0e6
  poisson_ratio: 0.46
  friction_coefficient: 0.04

wear:
  law: cross_shear_area
  creep: true
  gait_frequency_Hz: 1.0

schedule:
  initial_epochs_cycles: [2.5e5]
  step_cycles: 2.5e5             # loads renewed every 0.25 Mc (converged to about 1 %, docs/wear.md)
  end_cycles: 3.0e7
  wear_substep_cycles: 2.5e+5      # one surface update per load epoch
  creep_substeps_per_decade: 4.0   # creep stepped in log time: no step creeps past the contact (docs/wear.md)

arms: [coupled, fixed]
