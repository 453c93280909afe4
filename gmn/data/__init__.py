"""Data shipped with gmn (vocabularies, text embeddings, affinity priors) and the split rules of offline data roots."""
