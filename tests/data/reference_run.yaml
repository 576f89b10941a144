# The reference run of tests/integration/test_reference_run.py: a reduced demo (coarse mesh,
# 21 frames, 3 epochs to 3 Mc, both arms; about 10 s). Changing it means regenerating the
# reference (see that test's docstring).
name: reference
seed: 0
implant: {source: parametric, design: cr_conforming, element_size_m: 0.004, side: right}
subject: {trial_source: generic, body_mass_kg: 75.0, n_frames: 21}
load: {source: msk}
contact: {law: linear, elastic_modulus_Pa: 463.0e6, poisson_ratio: 0.46, friction_coefficient: 0.04}
wear: {law: cross_shear_area, creep: true, gait_frequency_Hz: 1.0}
schedule: {boundaries_cycles: [0, 5.0e5, 1.0e6, 3.0e6]}
arms: [coupled, fixed]
output: {vtu: false}
