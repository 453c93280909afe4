# Table IV row 2: LS only (local GINE; no global scan, no temporal scan).
model:
  config:
    local_scan: true
    global_scan: false
    temporal_scan: false
