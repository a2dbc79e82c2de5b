# TRANSITIONAL SHIM
from mcl.resampling.hypotheses import HypothesisParams as HypothesisParams
from mcl.resampling.hypotheses import cluster_log_weights as cluster_log_weights
from mcl.resampling.hypotheses import distinct_order as distinct_order
from mcl.resampling.hypotheses import keep_hypotheses as keep_hypotheses
