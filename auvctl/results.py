"""Deprecated alias of :mod:`auvctl.files` (renamed); removed in auvctl 0.5.0.

``import auvctl.results`` warns (DeprecationWarning) and gives the module
:mod:`auvctl.files` itself, so every name, and every patch of one, is shared.
"""

import sys

from . import _deprecations, files

_deprecations.warn("results", stacklevel=2)
sys.modules[__name__] = files
