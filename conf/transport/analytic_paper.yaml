# Closed-form transport in the paper's Phong form (Eq. 1-6 verbatim).
defaults:
  - analytic_schema
form: paper
orders: 0  # the paper's equations have no interreflection
