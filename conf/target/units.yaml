# The paper's simulated targets: 5-20 random cells of the 8x8 board switched on (Sec. 3.1).
defaults:
  - units_schema
