"""Data shipped with gmn: vocabularies, text embeddings, affinity priors."""
