# Table IV row 3: LS + GS (no temporal scan).
model:
  config:
    local_scan: true
    global_scan: true
    temporal_scan: false
