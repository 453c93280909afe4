# Table IV row 8: global scan over a random node order (RO).
model:
  config:
    ordering: random
