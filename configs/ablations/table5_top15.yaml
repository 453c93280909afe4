# Table V: target-aware order over the top-15 most relevant nodes only.
model:
  config:
    top_k: 15
