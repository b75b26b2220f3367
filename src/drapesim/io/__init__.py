"""Readers and writers at the edges: TOML inputs, CSV data, result files."""
