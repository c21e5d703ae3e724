# Forward flexion 0-90 deg on the thesis subject typed in from its tables (the reproduction runs), only the moment about the movement axis enforced (Chapter 8), torus-obstacle paths with bulging.
name: thesis_flexion_axis
subject: subjects/thesis_deltoid.yaml
movement: {kind: flexion, start_deg: 0, stop_deg: 90, step_deg: 1, duration_s: 2.0, profile: minimum_jerk}
paths: {model: torus, bulging: true, bone_correction: true}
dynamics: {gravity_m_s2: 9.81, cost_exponent: 3, enforce: movement_axis}
output: {root: ../data/processed, reports: ../reports}
