# TRANSITIONAL SHIM
from mcl.recovery.augmented import AUGMENTED_MODES as AUGMENTED_MODES
from mcl.recovery.augmented import AugmentedParams as AugmentedParams
from mcl.recovery.augmented import AugmentedState as AugmentedState
from mcl.recovery.augmented import _ema as _ema
