"""Environments: the offline scene reader, gmn/ObjectNav-v0, evaluation episodes, the live AI2-THOR adapter."""
