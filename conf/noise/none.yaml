defaults:
  - schema
enabled: false
