# Table IV row 9: temporal scan current-to-past (C-P).
model:
  config:
    temporal_order: reversed
