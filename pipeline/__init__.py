"""The `mcl` command line and the orchestration of converters, filter and recordings."""
