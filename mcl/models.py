# TRANSITIONAL SHIM
from mcl.geometry import laser_pose as laser_pose
from mcl.sensors.beam import beam_loglik_range_table as beam_loglik_range_table
from mcl.sensors.beam_model import Admissible as Admissible
from mcl.sensors.beam_model import BeamModel as BeamModel
from mcl.sensors.likelihood_field import LikelihoodFieldModel as LikelihoodFieldModel
