"""Results and their presentation: result types, the rerun/CSV/PNG/JSON writers, the report.

The only layer that imports rerun and matplotlib.
"""
