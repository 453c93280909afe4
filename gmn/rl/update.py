"""Turn a filled RolloutStorage into gradients: sequence replay + GAE + the chosen loss.

The functions return the loss terms and leave stepping the optimiser to the caller (the
LightningModule), so gradient sync, clipping and logging stay outside the algorithm.
"""

from __future__ import annotations

from typing import Iterator

import torch

from gmn.rl.config import AlgoConfig
from gmn.rl.gae import gae
from gmn.rl.losses import LossTerms, a2c_loss, dagger_loss, distance_loss, imitation_loss, ppo_loss
from gmn.rl.storage import RolloutStorage


def advantages(storage: RolloutStorage, next_value: torch.Tensor, next_done: torch.Tensor,
               algo: AlgoConfig) -> tuple[torch.Tensor, torch.Tensor]:
    return gae(storage.rewards, storage.values, storage.dones, next_value, next_done, algo.gamma, algo.gae_lambda)


def _with_distance(terms: LossTerms, policy, out: torch.Tensor, distance: torch.Tensor, algo: AlgoConfig) -> LossTerms:
    """``algo.distance_coef`` > 0: add the distance head's auxiliary loss on the LSTM output out (L, B, H)."""
    if algo.distance_coef <= 0.0:
        return terms
    d = distance_loss(policy.distance_head(out).squeeze(-1), distance, algo.distance_cap)
    return terms._replace(loss=terms.loss + algo.distance_coef * d, distance=d.detach())


def a2c_step(policy, storage: RolloutStorage, adv: torch.Tensor, ret: torch.Tensor, algo: AlgoConfig,
             ) -> tuple[LossTerms, torch.Tensor]:
    """Replay the whole rollout (BPTT over ``rollout_steps``) and return (loss terms, replay logp error).

    The replay error — max |logπ_replay − logπ_rollout| — is 0 up to float error when the sequence
    replay matches the rollout; it is logged so a drift between step and forward_sequence shows.
    """
    logits, values, _, out = policy.forward_sequence(storage.obs, storage.actions, storage.dones, storage.state0,
                                                     features=True)
    terms = a2c_loss(logits, values, storage.actions, adv, ret, algo.entropy_coef, algo.value_coef)
    terms = _with_imitation(terms, logits, storage.expert, storage.expert_mask, algo)
    terms = _with_distance(terms, policy, out, storage.distance, algo)
    with torch.no_grad():
        logp = torch.log_softmax(logits.float(), -1).gather(-1, storage.actions.unsqueeze(-1)).squeeze(-1)
        err = (logp - storage.logp).abs().max()
    return terms, err


def _with_imitation(terms: LossTerms, logits: torch.Tensor, expert: torch.Tensor, expert_mask: torch.Tensor,
                    algo: AlgoConfig) -> LossTerms:
    """a2c/ppo with ``imitation_coef`` > 0: the expert-action cross-entropy as an auxiliary loss."""
    if algo.imitation_coef <= 0.0:
        return terms
    mask = expert_mask if algo.imitation_target == "optimal_set" else None
    return terms._replace(loss=terms.loss + algo.imitation_coef * imitation_loss(logits, expert, mask))


def dagger_step(policy, storage: RolloutStorage, ret: torch.Tensor, algo: AlgoConfig) -> tuple[LossTerms, torch.Tensor]:
    """Replay the rollout and return (DAgger loss terms, agreement): the fraction of visited states
    where the policy's argmax is the expert's action (with ``imitation_target='optimal_set'``: one
    of the optimal actions) — the greedy policy's imitation accuracy."""
    logits, values, _, out = policy.forward_sequence(storage.obs, storage.actions, storage.dones, storage.state0,
                                                     features=True)
    mask = storage.expert_mask if algo.imitation_target == "optimal_set" else None
    terms = dagger_loss(logits, values, storage.expert, ret, algo.imitation_coef, algo.value_coef, mask,
                        algo.false_done_coef)
    terms = _with_distance(terms, policy, out, storage.distance, algo)
    with torch.no_grad():
        greedy = logits.argmax(-1)
        if mask is None:
            agreement = (greedy == storage.expert).float().mean()
        else:  # the greedy action is one of the optimal ones
            agreement = ((mask >> greedy) & 1).float().mean()
    return terms, agreement


def ppo_minibatches(storage: RolloutStorage, adv: torch.Tensor, ret: torch.Tensor, algo: AlgoConfig,
                    generator: torch.Generator) -> Iterator[dict]:
    """Minibatches by ENVIRONMENT, so every minibatch holds whole sequences the recurrent state can replay."""
    for _ in range(algo.ppo_epochs):
        perm = torch.randperm(storage.num_envs, generator=generator)
        for envs in perm.chunk(algo.ppo_minibatches):
            mb = storage.env_slice(envs.to(storage.actions.device))
            mb["advantages"], mb["returns"] = adv[:, envs], ret[:, envs]
            yield mb


def ppo_step(policy, mb: dict, algo: AlgoConfig) -> LossTerms:
    logits, values, _, out = policy.forward_sequence(mb["obs"], mb["actions"], mb["dones"], mb["state0"], features=True)
    terms = ppo_loss(logits, values, mb["actions"], mb["logp"], mb["advantages"], mb["returns"],
                     algo.ppo_clip, algo.entropy_coef, algo.value_coef)
    terms = _with_imitation(terms, logits, mb["expert"], mb["expert_mask"], algo)
    return _with_distance(terms, policy, out, mb["distance"], algo)
