# Table V: target-aware order over the top-20 most relevant nodes only.
model:
  config:
    top_k: 20
