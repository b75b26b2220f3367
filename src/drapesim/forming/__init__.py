"""Matched-tool forming: any punch, die and blank holder (drapesim.contact shapes) over a
stack of plies, the tools' motion, the forming stage and what a run records.

``setup.build(config, fabric)`` makes a FormingSetup (model, stage, motion); the
scenario drapesim.scenarios.hemisphere runs it through the run harness (drapesim.run).
"""
