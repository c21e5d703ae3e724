"""The model layer: run config -> :class:`~msk_pipeline.core.model.ShoulderModel` -> results.

No file access: the stages read the artefacts they declare and hand them in
(:class:`~msk_pipeline.model.build.FrontEnd` for a subject given as meshes).

* :mod:`.build` builds the model of a run (subject tables or front-end tables);
* :mod:`.simulation` simulates it through the run's movement;
* :mod:`.tables` turns a result into the artefact tables;
* :mod:`.moment_arms` the moment-arm table, :mod:`.comparison` the other path models.
"""

from msk_pipeline.model.build import FrontEnd, build_model, model_from_tables
from msk_pipeline.model.simulation import SimulationResult, simulate_model

__all__ = ["FrontEnd", "SimulationResult", "build_model", "model_from_tables", "simulate_model"]
