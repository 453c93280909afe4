# Table IV row 6: learnable, randomly initialised LS edge prior (L-R).
model:
  config:
    edge_prior: random_learnable
