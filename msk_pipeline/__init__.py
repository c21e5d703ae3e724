"""msk-pipeline: subject-specific shoulder modelling with the torus-obstacle method.

Layers (docs/architecture.md): a pure computational core (:mod:`msk_pipeline.core`), typed
configuration models (:mod:`msk_pipeline.config`), the model layer that turns configs into
models and results (:mod:`msk_pipeline.model`), artefact input/output (:mod:`msk_pipeline.io`),
one thin module per pipeline stage (:mod:`msk_pipeline.stages`) and the command line
(:mod:`msk_pipeline.cli`).  All quantities inside the code are SI (metres, newtons, seconds,
radians); anything written to disk carries its unit in the column or key name.

The library in three calls (:mod:`msk_pipeline.api`, imported on first use)::

    import msk_pipeline as msk
    run = msk.load_run("configs/thesis_abduction.yaml")
    result = msk.simulate(run, msk.build_model(run))
"""

__version__ = "0.2.1"

__all__ = ["__version__", "build_model", "load_run", "simulate"]


def __getattr__(name: str):
    if name in ("build_model", "load_run", "simulate"):
        from msk_pipeline import api

        return getattr(api, name)
    raise AttributeError(f"module 'msk_pipeline' has no attribute {name!r}")
