"""nlos_learn: reconstruction from stacks (datasets, models, solvers, training, evaluation).

Filled by the reconstruction work; it may import nlos_render, never the reverse.
"""
