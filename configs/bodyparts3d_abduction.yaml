# Abduction 0-90 deg of the BodyParts3D right shoulder (geometry from meshes:
# msk clean-mesh, attachments, tori, then simulate).
name: bodyparts3d_abduction
subject: subjects/bodyparts3d.yaml
movement:
  kind: abduction
  start_deg: 0
  stop_deg: 90
  step_deg: 1
seed: 0
