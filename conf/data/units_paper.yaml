# The materialised paper corpus (`nlos-generate corpus=units_paper`): 10^4 targets, 25 x 256 x 256.
defaults:
  - schema
source: corpus
corpus_dir: outputs/corpora/units_paper/default/corpus
