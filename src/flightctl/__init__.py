"""flightctl: nonlinear and adaptive flight control on the F-16 benchmark.

The public API in one place; importing it has no side effects (no compilation, no file I/O).
"""

from flightctl.model import F16, MorelliAero, f16_params

__version__ = "0.1.0"
__all__ = ["F16", "MorelliAero", "f16_params", "__version__"]
