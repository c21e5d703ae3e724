"""Old location of the torus wrap; it lives in :mod:`msk_pipeline.core.wrap.torus`.

Kept while the stages move to the model layer (issue 12); import from
``msk_pipeline.core.wrap.torus`` and ``msk_pipeline.core.flags`` instead.
"""

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.wrap.torus import WrapSide, arc_length_law_of_cosines, wrap_side

FLAG_INSIDE = PathFlag.INSIDE_SPHERE    # alias
FLAG_ON_AXIS = PathFlag.ON_AXIS         # alias

__all__ = ["FLAG_INSIDE", "FLAG_ON_AXIS", "WrapSide", "arc_length_law_of_cosines", "wrap_side"]
