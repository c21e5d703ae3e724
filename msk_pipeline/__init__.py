"""msk-pipeline: subject-specific shoulder modelling with the torus-obstacle method.

The package is organised as a pure computational core (:mod:`msk_pipeline.core`),
typed configuration models (:mod:`msk_pipeline.config`), artefact input/output
(:mod:`msk_pipeline.io`), one module per pipeline stage
(:mod:`msk_pipeline.stages`) and a thin command-line layer (:mod:`msk_pipeline.cli`).
All quantities inside the code are SI (metres, newtons, seconds, radians);
anything written to disk carries its unit in the column or key name.
"""

__version__ = "0.1.0"
