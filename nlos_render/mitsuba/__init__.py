"""Mitsuba 3 integration: the path-traced transport (``transport``: stock ``path``, the targeted
estimator, ``cell_paths``), the paper's Phong BSDF, XML scene export and the Dr.Jit variant."""
