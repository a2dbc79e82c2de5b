"""Rerun recordings of localization runs (I/O adapter: results -> .rrd)."""
