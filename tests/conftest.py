"""Suite-wide settings: the Numba threading layer the CLI uses (results do not depend on it)."""

import os

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
