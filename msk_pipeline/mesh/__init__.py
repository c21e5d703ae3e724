"""Mesh front end: cleaning raw segmentation meshes, their metrics, and a synthetic subject.

Meshes here are :class:`trimesh.Trimesh` objects in millimetres (see
:mod:`msk_pipeline.io.meshes`).
"""
