# TRANSITIONAL SHIM
"""Re-export of mcl.offline.genealogy and mcl.offline.smoothing under the old path."""

from mcl.offline.genealogy import GenealogyStep as GenealogyStep
from mcl.offline.genealogy import cluster_means as cluster_means
from mcl.offline.genealogy import cluster_parents as cluster_parents
from mcl.offline.genealogy import final_candidates as final_candidates
from mcl.offline.genealogy import smoothed_poses as smoothed_poses
from mcl.offline.smoothing import SMOOTH_SCORES as SMOOTH_SCORES
from mcl.offline.smoothing import SmoothingParams as SmoothingParams
