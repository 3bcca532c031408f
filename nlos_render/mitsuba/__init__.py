"""Mitsuba 3 integration: the path-traced transport (``transport``: stock ``path`` and the targeted
estimator), the paper's Phong BSDF, XML scene export and the Dr.Jit variant choice."""
