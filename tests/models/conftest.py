import pytest

from model_inputs import random_vocabulary


@pytest.fixture
def embeddings():
    """(E (6, 12), A (6, 6)) of a random tiny vocabulary."""
    return random_vocabulary()
