"""Localization from ranges (and optional bearings) to known landmarks, on the shared filter.

- :mod:`~mcl.landmarks.map`: the known landmarks and the measurement stream.
- :mod:`~mcl.landmarks.filter`: settings, the filter with roughening, and its run.
- The measurement model is :mod:`mcl.sensors.landmark` (Thrun Table 6.4).
"""

# TRANSITIONAL SHIM
from mcl.landmarks.filter import LandmarkConfig as LandmarkConfig
from mcl.landmarks.filter import LandmarkFilter as LandmarkFilter
from mcl.landmarks.filter import LandmarkRunResult as LandmarkRunResult
from mcl.landmarks.filter import LandmarkStepCallback as LandmarkStepCallback
from mcl.landmarks.filter import landmark_motion as landmark_motion
from mcl.landmarks.filter import make_landmark_filter as make_landmark_filter
from mcl.landmarks.filter import run_landmark_filter as run_landmark_filter
from mcl.landmarks.map import LandmarkMap as LandmarkMap
from mcl.landmarks.map import LandmarkSequence as LandmarkSequence
from mcl.resampling.roughening import RougheningParams as RougheningParams
from mcl.resampling.roughening import jitter_poses as jitter_poses
from mcl.resampling.roughening import roughen as roughen
from mcl.resampling.roughening import roughening_sigma as roughening_sigma
from mcl.sensors.landmark import LandmarkModel as LandmarkModel
from mcl.sensors.landmark import LandmarkScan as LandmarkScan
from mcl.sensors.landmark import LandmarkSensorParams as LandmarkSensorParams
from mcl.sensors.landmark import landmark_loglik as landmark_loglik
