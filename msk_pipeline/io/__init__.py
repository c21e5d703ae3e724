"""Reading and writing artefacts: atomic writes, manifests, locks, meshes."""
