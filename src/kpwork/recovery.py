"""``kpwork.recovery`` is ``kpwork.stages.pose_recovery`` (notebook 05's stage module) under
its earlier name: the one module object, so that older imports resolve."""

import sys

from .stages import pose_recovery as _stage

sys.modules[__name__] = _stage
