# Table IV row 9: temporal scan current-to-past (C-P).
model:
  config:
    temporal_order: reversed
    memory_mode: window   # a stream carries past->current scan states only; C-P rescans the window
