# The main job: humeral abduction 0-90 deg on the bundled subject, from raw meshes
# (data/raw/synthetic_shoulder, made by scripts/make_synthetic_subject.py) through clean-mesh,
# attachments and tori to the simulation, moment arms and validation.
# The thesis subject typed in from its tables runs as configs/thesis_abduction.yaml.
name: abduction
subject: subjects/synthetic_shoulder.yaml
movement: {kind: abduction, start_deg: 0, stop_deg: 90, step_deg: 1, duration_s: 2.0, profile: minimum_jerk}
paths: {model: torus, bulging: true, bone_correction: true}
dynamics: {gravity_m_s2: 9.81, cost_exponent: 3, enforce: movement_axis}
output: {root: ../data/processed, reports: ../reports}
