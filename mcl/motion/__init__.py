"""Motion models: how a control moves the particles (Thrun et al. 2005, chapter 5)."""
