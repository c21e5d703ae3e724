# Humeral abduction 0-90 deg on the thesis subject (Chapter 8) with the classic obstacle-set
# paths of Garner and Pandy (2000) beside the torus method (thesis Section 4.2.2): one sphere
# fixed to the humerus for all deltoid lines, at the GH centre, radius = humeral-head radius
# + soft-tissue margin (msk_pipeline.core.obstacle_set.default_obstacles; docs/interpretation.md).
name: abduction_obstacle_set
subject: subjects/thesis_deltoid.yaml
movement: {kind: abduction, start_deg: 0, stop_deg: 90, step_deg: 1, duration_s: 2.0, profile: minimum_jerk}
paths: {model: obstacle_set, bulging: false, bone_correction: false}
dynamics: {gravity_m_s2: 9.81, cost_exponent: 3, enforce: movement_axis}
output: {root: ../data/processed, reports: ../reports}
