"""Validation of a run against published references, EMG and the thesis (thesis Chapter 9).

* :mod:`~msk_pipeline.validation.references`: reference corridors (one CSV schema,
  documented in ``msk_pipeline/resources/reference/README.md``) and their loaders;
* :mod:`~msk_pipeline.validation.emg`: EMG envelopes from raw channels and their
  comparison with the model's normalised forces (Section 9.5);
* :mod:`~msk_pipeline.validation.metrics`: how well a curve sits in a corridor;
* :mod:`~msk_pipeline.validation.plots`: the figures, named after the thesis figures;
* :mod:`~msk_pipeline.validation.figures`: the catalogue of the report's figures;
* :mod:`~msk_pipeline.validation.anatomy`: anatomical checks of a mesh subject's paths;
* :mod:`~msk_pipeline.validation.report`: the self-contained HTML report.

Everything here is pure (data frames in, data frames or bytes out) except the
loaders, which read CSV files; :mod:`msk_pipeline.stages.validate` does the I/O.
"""
