"""Typed configuration: run configs and subject files, validated at the boundary."""

from msk_pipeline.config.load import load_run_config, load_subject, load_yaml  # noqa: F401
