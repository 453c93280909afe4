# Table IV rows 4 and 10: the full model (LS + GS + TS, learnable LLM edge prior, target order).
model:
  config:
    local_scan: true
    global_scan: true
    temporal_scan: true
    edge_prior: llm_learnable
    ordering: target
