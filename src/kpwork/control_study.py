"""``kpwork.control_study`` is ``kpwork.stages.control_simulation`` (notebook 07's stage
module) under its earlier name: the one module object, so that older imports resolve."""

import sys

from .stages import control_simulation as _stage

sys.modules[__name__] = _stage
