# Table I: Transformer layers in place of MambaNode and MambaTime, same T.
model:
  config:
    sequence_model: transformer
    memory_mode: window
