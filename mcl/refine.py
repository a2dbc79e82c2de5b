# TRANSITIONAL SHIM
"""Re-export of mcl.offline.refine under the old path."""

from mcl.offline.refine import path_energy as path_energy
from mcl.offline.refine import refine_paths as refine_paths
from mcl.offline.smoothing import RefineParams as RefineParams
