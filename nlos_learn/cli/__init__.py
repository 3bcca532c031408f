"""Command-line apps of reconstruction (Hydra): ``nlos-train``, ``nlos-eval`` and ``nlos-bound``."""
