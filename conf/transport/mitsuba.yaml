# Path-traced with Mitsuba 3: the targeted three-bounce estimator by default
# (transport.estimator=path for the stock path tracer). Sample count: render.spp.
defaults:
  - mitsuba_schema
