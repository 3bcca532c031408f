# Closed-form three-bounce transport, radiometric form (what a path tracer must agree with).
defaults:
  - analytic_schema
