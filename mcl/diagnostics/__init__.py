"""Truth-free health signals of the filter: scan agreement and per-step health."""
