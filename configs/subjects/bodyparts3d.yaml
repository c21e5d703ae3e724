# Right shoulder of the BodyParts3D 4.0 atlas (DBCLS; CC BY-SA 2.1 JP; Mitsuhashi et al.,
# Nucleic Acids Res. 2009;37:D782-5), see ../shared/data/real/bodyparts3d/PROVENANCE.md.
# Geometry from meshes (stages clean-mesh, attachments, tori); muscle parameters as in
# thesis_deltoid.yaml (Havelkova, Tables 8.5-8.7).  The clavicular part is CL, the
# acromial AC, the spinal (scapular) SC.
# Scan frame: LPS millimetres (+X subject left, +Y posterior, +Z superior), one frame for
# all meshes.  Regions below are boxes in that frame; see docs/notes/mesh_geometry.md.
name: bodyparts3d
description: "BodyParts3D atlas right shoulder (adult male), deltoid in three parts, geometry from meshes"
citation: "BodyParts3D, (c) The Database Center for Life Science licensed under CC Attribution-Share Alike 2.1 Japan"
side: right
frames:
  # Overwritten by the attachments stage (frames.csv); kept for the schema.
  gh_center_humerus_mm: [0, 0, -135.51]
bone_ellipse:
  # Replaced by bone_ellipse.csv of the tori stage for a mesh subject.
  a_mm: 24.0
  b_mm: 22.0
segment:   # Table 8.5 (units kg m^2 for its inertia columns)
  skin: {a_m: 0.0717, b_m: 0.0446, l_m: 0.306, density_kg_m3: 940}
  soft_tissue: {a_m: 0.0611, b_m: 0.0349, l_m: 0.306, density_kg_m3: 1000}
  bone: {a_m: 0.0136, b_m: 0.0098, l_m: 0.306, density_kg_m3: 1900}
  canal: {a_m: 0.0075, b_m: 0.0059, l_m: 0.2909}
muscles:
  - name: deltoid
    parts:
      - id: AC
        name: acromial
        f_max_n: 1142.6     # Table 8.6
        hill: {c_fast: 0.467, l_fib_m: 0.108, c_mvl: 1.4, c_pe: 5.0, c_sh: 0.4, l_ofib_m: 0.151, l_opt_m: 0.165, pe_max: 0.6}  # Table 8.7
      - id: CL
        name: clavicular
        f_max_n: 1142.6     # Table 8.6
        hill: {c_fast: 0.39, l_fib_m: 0.098, c_mvl: 1.4, c_pe: 5.0, c_sh: 0.4, l_ofib_m: 0.176, l_opt_m: 0.194, pe_max: 0.6}  # Table 8.7
      - id: SC
        name: scapular
        f_max_n: 259.9     # Table 8.6
        hill: {c_fast: 0.39, l_fib_m: 0.137, c_mvl: 1.4, c_pe: 5.0, c_sh: 0.4, l_ofib_m: 0.173, l_opt_m: 0.191, pe_max: 0.6}  # Table 8.7
meshes:
  unit: mm
  humerus: ../../../shared/data/real/bodyparts3d/right_humerus.ply
  scapula: ../../../shared/data/real/bodyparts3d/right_scapula.ply
  clavicle: ../../../shared/data/real/bodyparts3d/right_clavicle.ply
  frames:
    # LPS scan: subject lateral of a right shoulder is -X.  Superior stays minus the humerus
    # long axis (the thesis rest pose: arm hanging, bone frames parallel to global); the
    # atlas humerus is about 9 deg off the scan Z axis, so lateral is made perpendicular to it.
    lateral: [-1, 0, 0]
  clean:
    # The atlas clavicular part has genus 26 and 79 self-intersecting faces (decimation
    # artefacts, PROVENANCE.md); MeshFix moves its surface by 5-7 mm to remove them.
    max_hausdorff_mm_by_mesh: {CL: 8.0}
  lines_per_cm2: 1.0
  grid_spacing_mm: 1.0
  kmeans_inits: 10
  parts:
    AC:
      mesh: ../../../shared/data/real/bodyparts3d/right_deltoid_acromial.ply
      origin:
        bone: scapula
        region_name: acromion (lateral border, top of the scapula)
        region: {min_mm: [null, null, 1328], max_mm: [-140, null, null]}
      insertion:
        bone: humerus
        # deltoid tuberosity: distal end of the muscle, about 37-52 % of the humerus length below
        # the head top (Z 1336.5); excludes the wrapping contact over the head and tubercle
        region_name: deltoid tuberosity
        region: {min_mm: [null, null, 1180], max_mm: [null, null, 1225]}
    CL:
      mesh: ../../../shared/data/real/bodyparts3d/right_deltoid_clavicular.ply
      origin:
        bone: clavicle
        # lateral third of the clavicle (X -145.3 ... -9.7)
        region_name: clavicle lateral third
        region: {max_mm: [-100, null, null]}
      insertion:
        bone: humerus
        region_name: deltoid tuberosity
        region: {min_mm: [null, null, 1180], max_mm: [null, null, 1225]}
    SC:
      mesh: ../../../shared/data/real/bodyparts3d/right_deltoid_spinal.ply
      origin:
        bone: scapula
        # posterior scapula: the lateral spine and the posterior acromion, above Z 1320 (7 mm above
        # the GH centre); the medial spine descends to the GH height, where Step II of Section 7.2
        # (radius = height of the origin above the torus plane) gives no torus
        region_name: scapular spine
        region: {min_mm: [null, -50, 1320]}
      insertion:
        bone: humerus
        region_name: deltoid tuberosity
        region: {min_mm: [null, null, 1180], max_mm: [null, null, 1225]}
