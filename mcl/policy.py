# TRANSITIONAL SHIM
from mcl.resampling.policy import AllOf as AllOf
from mcl.resampling.policy import AnyOf as AnyOf
from mcl.resampling.policy import EssBelow as EssBelow
from mcl.resampling.policy import EveryN as EveryN
from mcl.resampling.policy import OnMotion as OnMotion
from mcl.resampling.policy import PolicyState as PolicyState
from mcl.resampling.policy import ResamplePolicy as ResamplePolicy
from mcl.resampling.policy import make_policy as make_policy
