# An explicit pattern, row 0 at the top as seen from the camera: here the paper's
# hand-made "T" on the 8x8 board. Override target.rows with your own rows.
defaults:
  - pattern_schema
rows:
  - [0, 1, 1, 1, 1, 1, 1, 0]
  - [0, 1, 1, 1, 1, 1, 1, 0]
  - [0, 0, 0, 1, 1, 0, 0, 0]
  - [0, 0, 0, 1, 1, 0, 0, 0]
  - [0, 0, 0, 1, 1, 0, 0, 0]
  - [0, 0, 0, 1, 1, 0, 0, 0]
  - [0, 0, 0, 1, 1, 0, 0, 0]
  - [0, 0, 0, 0, 0, 0, 0, 0]
