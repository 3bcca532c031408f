"""The Bayes reference: the units posterior (``posterior``), sampled by parallel tempering
(``tempering``), descended by local search (``search``); nlos-bound (``bound``, ``pair_bound``)."""
