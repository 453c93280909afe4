# Graph-Mamba's own heuristic: nodes ordered by degree (target last).
model:
  config:
    ordering: degree
