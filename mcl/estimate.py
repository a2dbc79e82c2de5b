# TRANSITIONAL SHIM
from mcl.estimation.estimate import Estimate as Estimate
from mcl.estimation.estimate import EstimatorParams as EstimatorParams
from mcl.estimation.estimate import cluster_labels as cluster_labels
from mcl.estimation.estimate import estimate_pose as estimate_pose
from mcl.estimation.estimate import estimate_pose_labelled as estimate_pose_labelled
from mcl.estimation.estimate import weighted_mean_cov as weighted_mean_cov
