"""The camera: Poisson-Gaussian noise, background and quantisation (``noise.NoiseModel``), and
the compiled capture kernels that sample it (``fast_capture``, ``vector_capture``,
``factored_capture``)."""
