"""Offline estimates of a whole run: the genealogy's ancestral paths, their refinement."""
