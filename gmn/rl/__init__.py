"""Reinforcement learning pieces: rollout storage, advantage estimation, losses, vector envs."""
