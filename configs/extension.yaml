# Extension (backward flexion) 0-45 deg on the thesis subject (Chapter 8), torus-obstacle paths with bulging.
name: extension
subject: subjects/thesis_deltoid.yaml
movement: {kind: extension, start_deg: 0, stop_deg: 45, step_deg: 1, duration_s: 2.0, profile: minimum_jerk}
paths: {model: torus, bulging: true, bone_correction: true}
dynamics: {gravity_m_s2: 9.81, cost_exponent: 3, enforce: movement_axis}
output: {root: ../data/processed, reports: ../reports}
