"""Sensitivity analysis of the line forces (thesis Section 9.4, Table 9.3, and beyond).

* :mod:`~msk_pipeline.sensitivity.parameters`: perturbing config-level inputs (any value
  of the run config or subject file) and evaluating the perturbed model;
* :mod:`~msk_pipeline.sensitivity.oat`: the thesis's one-at-a-time study;
* :mod:`~msk_pipeline.sensitivity.global_analysis`: Sobol (Saltelli) and Morris with SALib;
* :mod:`~msk_pipeline.sensitivity.execution`: serial, joblib and Dask backends with a
  chunked on-disk store (streaming, resume, failures kept);
* :mod:`~msk_pipeline.sensitivity.plots`: heat map and bar plots.

The stage that ties them together is :func:`msk_pipeline.stages.sensitivity.run_sensitivity`.
"""

from msk_pipeline.sensitivity.execution import Failure, SampleResults, run_samples
from msk_pipeline.sensitivity.parameters import ModelFunction, Perturbation, Target, Variable

__all__ = ["Failure", "ModelFunction", "Perturbation", "SampleResults", "Target", "Variable", "run_samples"]
