"""Graph-MambaNav model (paper §IV, Alg. 1)."""
