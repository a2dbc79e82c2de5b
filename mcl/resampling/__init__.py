"""Resampling: the resamplers, when to resample, how many particles and which to keep."""
