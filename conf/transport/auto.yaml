# The closed form where it is exact for the scene (planar target cells, occluder clear of the
# light paths, higher bounces below the tolerance), Mitsuba's path tracer otherwise; the choice
# and its reasons are logged and written to meta.json (transport.auto).
defaults:
  - auto_schema
