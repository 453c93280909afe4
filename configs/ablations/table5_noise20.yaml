# Table V: all-22 order with 20% of symmetric off-diagonal prior entries replaced by U[0,1].
model:
  config:
    prior_noise: 0.20
    prior_noise_seed: 0
