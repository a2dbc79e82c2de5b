"""Calibration from data: the beam model's intrinsics (EM) and the odometry noise (ML alphas).

``beam_mixture`` holds the beam model's mixture (Thrun Table 6.1) as fitted, ``beam_em`` its EM
(Table 6.2), ``slices`` the model next to the data for plots, and ``motion_alphas`` the
maximum-likelihood alphas of the odometry motion model (Table 5.6).
"""
