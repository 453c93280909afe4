"""``build_policy``: a ``ModelConfig`` → a ready ``GraphMambaNavPolicy`` (vocabulary, E and A resolved).

Everything the model needs besides its weights is named in the config (vocabulary, text-embedding
table, prior, noise), so a checkpoint that stores the config rebuilds the model on its own.
"""

from __future__ import annotations

import torch

from gmn.models.config import ModelConfig
from gmn.models.policy import GraphMambaNavPolicy


def build_policy(config: ModelConfig) -> GraphMambaNavPolicy:
    """Resolve the vocabulary, text embeddings E (N, k) and affinity prior A (N, N), then build.

    ``prior_noise > 0`` corrupts the prior (paper Table V) before it is used for both the node
    order and the edge initialisation.
    """
    from gmn.data.embeddings import load_text_embeddings
    from gmn.data.priors import corrupt_prior, load_prior
    from gmn.data.vocabulary import load_vocabulary

    vocab = load_vocabulary(config.vocabulary)
    embeddings = load_text_embeddings(config.text_embeddings, vocab)  # (N, k)
    prior = load_prior(config.prior, vocab)  # (N, N)
    if config.prior_noise > 0:
        prior = corrupt_prior(prior, config.prior_noise, config.prior_noise_seed)
    return GraphMambaNavPolicy(config, torch.from_numpy(embeddings).float(), torch.from_numpy(prior).float())
