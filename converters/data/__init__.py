"""Bundled data (Wean Hall map and logs, gzipped) and the shipped default configuration."""
