# Table IV row 7: fixed LLM-derived LS edge prior (F-LLM).
model:
  config:
    edge_prior: llm_fixed
