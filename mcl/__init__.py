"""Pure-compute Monte Carlo localization: arrays and parameter dataclasses in, arrays out.

Nothing in this package reads files, MCAP or Rerun; importing it does no work.
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
