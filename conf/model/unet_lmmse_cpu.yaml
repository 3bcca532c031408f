# unet_cpu behind the lmmse physics front (nlos_learn/models/front.py): the stack standardised
# per pixel plus its linear-MMSE estimate of f as one more channel. The best learned model of
# the attainable scene (benchmarks/bench_rivals.py); experiment=best_cpu trains it.
defaults:
  - unet_cpu
front: lmmse
