"""Eq. (1) for grid vertex sets, and the scorer for any mesh.

Named ``evaluation`` rather than ``evaluate`` so that ``surfopt.evaluate`` stays the function.
"""
