# Composed on the fly (nothing written): the corpus `nlos-generate corpus=units_small` would
# write (64 targets, 25 x 32 x 32 px, 8x8 cells) and its split.
defaults:
  - schema
source: stream
generate: [corpus=units_small]
