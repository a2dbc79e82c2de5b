# TRANSITIONAL SHIM
from mcl.resampling.kld import KldParams as KldParams
from mcl.resampling.kld import kld_bound as kld_bound
from mcl.resampling.kld import kld_count as kld_count
