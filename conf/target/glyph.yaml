# A glyph (0-9, A H V X F L K Z) from the DejaVu Sans Bold outline, area-rasterised onto the
# board's cell grid (use a finer grid, e.g. scene.target.cells=[32,32]).
defaults:
  - glyph_schema
glyph: H
