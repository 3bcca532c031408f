"""The Bayes reference: the units posterior (``posterior``), sampled by parallel tempering
(``tempering``), descended by local search (``search``); the ``nlos-bound`` sweep (``bound``)."""
