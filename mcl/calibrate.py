# TRANSITIONAL SHIM
from mcl.calibration.beam_em import BeamEmResult as BeamEmResult
from mcl.calibration.beam_em import beam_log_likelihood as beam_log_likelihood
from mcl.calibration.beam_em import beam_responsibilities as beam_responsibilities
from mcl.calibration.beam_em import fit_beam_model as fit_beam_model
from mcl.calibration.beam_mixture import MIN_WEIGHT as MIN_WEIGHT
from mcl.calibration.beam_mixture import BeamIntrinsics as BeamIntrinsics
from mcl.calibration.beam_mixture import beam_component_densities as beam_component_densities
from mcl.calibration.beam_mixture import sample_beam_model as sample_beam_model
from mcl.calibration.motion_alphas import AlphaFit as AlphaFit
from mcl.calibration.motion_alphas import MotionResiduals as MotionResiduals
from mcl.calibration.motion_alphas import fit_motion_alphas as fit_motion_alphas
from mcl.calibration.motion_alphas import motion_residuals as motion_residuals
from mcl.calibration.motion_alphas import motion_segments as motion_segments
from mcl.calibration.motion_alphas import sample_motion_residuals as sample_motion_residuals
from mcl.calibration.slices import ModelSlice as ModelSlice
from mcl.calibration.slices import model_slice as model_slice
