# Fig. 4: the memory length T = 4 (the sweep's other points are the base config's T).
model:
  config:
    memory_length: 4
