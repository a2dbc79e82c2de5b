"""Pure-compute Monte Carlo localization: arrays and parameter dataclasses in, arrays out.

Nothing in this package reads files, MCAP or Rerun; importing it imports the modules and does
no other work (Numba kernels compile on first use). The names below are the public API; the
subpackages hold the parts (motion, sensors, raycast, resampling, recovery, estimation,
diagnostics, offline, evaluation, landmarks).
"""

from mcl.config import FilterConfig
from mcl.diagnostics.agreement import AgreementMap, ScanAgreement
from mcl.diagnostics.health import StepHealth
from mcl.estimation.estimate import Estimate, EstimatorParams
from mcl.filter import ParticleFilter
from mcl.geometry import compose, compose_delta, inverse, odometry_delta, wrap_angle, wrap_angles
from mcl.initialization import FreeSpace, init_gaussian, init_uniform_free
from mcl.localize import PreparedMap, make_sensor, prepare_map, run_filter
from mcl.motion.odometry import OdometryMotionParams
from mcl.offline.best_path import smoothed_view
from mcl.offline.smoothing import SmoothingParams
from mcl.params import ParamDoc, param_doc, param_docs
from mcl.particles import Particles
from mcl.raycast.registry import CASTER_NAMES, RAY_CASTERS, make_caster
from mcl.recovery.augmented import AugmentedParams
from mcl.resampling.hypotheses import HypothesisParams
from mcl.resampling.kld import KldParams
from mcl.resampling.resamplers import RESAMPLERS
from mcl.run import RecoverySeries, RunResult
from mcl.sensors.beam import BeamModelParams
from mcl.sensors.likelihood_field import LikelihoodFieldParams
from mcl.sensors.protocol import SensorModel
from mcl.sensors.scan_geometry import ScanGeometry
from mcl.types import Control, OccupancyGrid, OdometrySequence, Scan, ScanSequence

__version__ = "0.1.0"

__all__ = [
    "CASTER_NAMES",
    "RAY_CASTERS",
    "RESAMPLERS",
    "AgreementMap",
    "AugmentedParams",
    "BeamModelParams",
    "Control",
    "Estimate",
    "EstimatorParams",
    "FilterConfig",
    "FreeSpace",
    "HypothesisParams",
    "KldParams",
    "LikelihoodFieldParams",
    "OccupancyGrid",
    "OdometryMotionParams",
    "OdometrySequence",
    "ParamDoc",
    "ParticleFilter",
    "Particles",
    "PreparedMap",
    "RecoverySeries",
    "RunResult",
    "Scan",
    "ScanAgreement",
    "ScanGeometry",
    "ScanSequence",
    "SensorModel",
    "SmoothingParams",
    "StepHealth",
    "__version__",
    "compose",
    "compose_delta",
    "init_gaussian",
    "init_uniform_free",
    "inverse",
    "make_caster",
    "make_sensor",
    "odometry_delta",
    "param_doc",
    "param_docs",
    "prepare_map",
    "run_filter",
    "smoothed_view",
    "wrap_angle",
    "wrap_angles",
]
