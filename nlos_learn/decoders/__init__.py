"""Physics-based decoders of a stack: the exact lattice (certified MAP) decoder, the numerical
solvers (Tikhonov, TSVD, FISTA, Jansson-Van Cittert), posterior refinement of a model's output."""
