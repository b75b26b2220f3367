"""Scenarios: a configuration becomes a Model and a Control, runs, and writes results."""
