# Paper (Sec. 2.2.2): sum_k gamma_k MSE_k + alpha sum_k beta_k (1 - SSIM_k), coarse to fine.
defaults:
  - schema
gamma: [0.6, 0.8, 1.0]
beta: [0.6, 0.8, 1.0]
alpha: 0.05
