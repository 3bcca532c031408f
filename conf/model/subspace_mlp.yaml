# The physics-aware reconstructor (nlos_learn/models/subspace.py): the stack projected onto the
# analytic basis's singular vectors, Wiener-filtered with this stack's own noise estimate, then
# an MLP to the 64 cell values. Any stack size; needs a corpus composed from the analytic basis.
defaults:
  - schema
name: subspace_mlp
hidden: 512
layers: 3
prior_var: 0.2
head: sigmoid
