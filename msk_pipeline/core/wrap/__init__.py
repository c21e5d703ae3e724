"""Wrapping of one line segment over one obstacle shape, in the shape's own frame (pure, vectorised).

* :mod:`~msk_pipeline.core.wrap.torus`: the torus obstacle of the thesis (Section 7.1);
* :mod:`~msk_pipeline.core.wrap.sphere`, :mod:`~msk_pipeline.core.wrap.cylinder`,
  :mod:`~msk_pipeline.core.wrap.ellipsoid`: the shapes of the obstacle-set method
  (Garner and Pandy 2000), each returning a :class:`~msk_pipeline.core.wrap.base.Wrap`.
"""
