"""Numba kernels: functions of arrays and scalars only, no Python objects.

Each module is testable alone; orchestration lives outside this package.
"""
