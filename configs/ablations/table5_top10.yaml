# Table V: target-aware order over the top-10 most relevant nodes only.
model:
  config:
    top_k: 10
