# Table IV row 5: fixed random LS edge prior (F-R).
model:
  config:
    edge_prior: random_fixed
