# Table V: target-aware order over the top-5 most relevant nodes only.
model:
  config:
    top_k: 5
