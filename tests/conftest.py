"""Shared fixtures: the repository root, ../shared (optional) and the thesis model."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
CONFIGS = ROOT / "configs"


def shared_or_skip(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"needs {path} (the ../shared folder beside the clone is absent)")
    return path


@pytest.fixture(scope="session")
def thesis_model():
    from msk_pipeline.config import load_subject
    from msk_pipeline.model.build import model_from_tables

    return model_from_tables(load_subject(CONFIGS / "subjects" / "thesis_deltoid.yaml"))


@pytest.fixture(scope="session")
def literal_model():
    from msk_pipeline.config import load_subject
    from msk_pipeline.model.build import model_from_tables

    return model_from_tables(load_subject(CONFIGS / "subjects" / "thesis_deltoid_literal.yaml"))
