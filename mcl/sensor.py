# TRANSITIONAL SHIM
from mcl.geometry import laser_pose as laser_pose
from mcl.sensors.beam import BeamModelParams as BeamModelParams
from mcl.sensors.beam import BeamTable as BeamTable
from mcl.sensors.beam import _z_bin_of_cm as _z_bin_of_cm
from mcl.sensors.beam import beam_loglik_expected as beam_loglik_expected
from mcl.sensors.beam import beam_loglik_range_table as beam_loglik_range_table
from mcl.sensors.beam import beam_probability as beam_probability
from mcl.sensors.beam import build_beam_table as build_beam_table
from mcl.sensors.end_point import end_point_distances as end_point_distances
from mcl.sensors.end_point import end_point_near_mask as end_point_near_mask
from mcl.sensors.likelihood_field import LikelihoodFieldParams as LikelihoodFieldParams
from mcl.sensors.likelihood_field import likelihood_field_loglik as likelihood_field_loglik
from mcl.sensors.protocol import SensorModel as SensorModel
from mcl.sensors.scan_geometry import ScanGeometry as ScanGeometry
