# TRANSITIONAL SHIM
"""Re-export of mcl.evaluation under the old path."""

from mcl.evaluation.agreement import AgreementMetrics as AgreementMetrics
from mcl.evaluation.agreement import agreement_metrics as agreement_metrics
from mcl.evaluation.agreement import odometry_jumps_m as odometry_jumps_m
from mcl.evaluation.agreement import path_signals as path_signals
from mcl.evaluation.agreement import scan_agreement_many as scan_agreement_many
from mcl.evaluation.consistency import median_pairwise_distance_m as median_pairwise_distance_m
from mcl.evaluation.interpolate import interpolate_poses as interpolate_poses
from mcl.evaluation.truth import TruthMetrics as TruthMetrics
from mcl.evaluation.truth import first_settled_index as first_settled_index
from mcl.evaluation.truth import truth_metrics as truth_metrics
