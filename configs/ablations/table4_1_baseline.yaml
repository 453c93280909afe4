# Table IV row 1: no graph (V + previous action only).
model:
  config:
    graph: false
