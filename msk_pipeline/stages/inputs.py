"""What the stages read from a run folder: the front-end artefacts of a mesh subject.

The ``attachments`` and ``tori`` stages write the subject's tables (Tables 8.1-8.4 of
that subject); :func:`read_front_end` reads them, hash-checked, for the model layer
(:func:`msk_pipeline.model.build.build_model`).
"""

from __future__ import annotations

from pathlib import Path

from msk_pipeline.config.load import Run
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.model.build import FRONT_END_FILES, FrontEnd, build_model


def read_front_end(folder: str | Path) -> FrontEnd:
    """The front-end tables in run folder ``folder`` (ArtefactError when one is missing or stale)."""
    rf = RunFolder(folder)
    t = {name: rf.read_csv(name, expect_stage=stage) for name, stage in FRONT_END_FILES.items()}
    return FrontEnd(attachments=t["attachments.csv"], tori=t["tori.csv"], pcsa=t["pcsa.csv"],
                    bone_ellipse=t["bone_ellipse.csv"], frames=t["frames.csv"], folder=str(folder))


def front_end_of(run: Run) -> FrontEnd | None:
    """The front-end tables of ``run`` when its subject is given as meshes, else None."""
    return None if run.subject.has_tables else read_front_end(run.folder)


def model_of(run: Run) -> ShoulderModel:
    """The model of ``run``, built from what its run folder holds."""
    return build_model(run, front_end_of(run))
