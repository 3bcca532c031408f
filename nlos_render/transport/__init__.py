"""Light transport A(l): the closed form (``analytic``), its quadrature rules, the choice between
backends (``auto``), low-rank basis factors and the closed form/Monte Carlo cross-checks."""
