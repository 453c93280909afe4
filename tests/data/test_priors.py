"""Affinity priors A: shipped matrices, validation, noise study, relation variance, co-occurrence."""

import json

import numpy as np
import pytest

from gmn.data import priors
from gmn.data.priors import (corrupt_prior, cooccurrence_prior, load_prior, random_prior, relation_variance,
                             save_prior, training_scenes, validate_prior)
from gmn.data.vocabulary import Vocabulary, load_vocabulary


def small_vocab(*cats: str) -> Vocabulary:
    return Vocabulary(name="tiny", categories=tuple(cats), room_types={"room": tuple(cats)})


def assert_prior(A, n):
    assert A.shape == (n, n) and A.dtype == np.float32
    np.testing.assert_array_equal(A, A.T)
    np.testing.assert_array_equal(np.diag(A), 1.0)
    assert A.min() >= 0.0 and A.max() <= 1.0


@pytest.mark.parametrize("name, n", [("ai2thor", 22), ("robothor", 12)])
def test_shipped_llm_prior_loads_with_provenance(name, n):
    vocab = load_vocabulary(name)
    A = load_prior("llm", vocab)
    assert_prior(A, n)
    doc = json.loads((priors.PRIOR_DIR / f"llm_{name}.json").read_text())
    assert doc["categories"] == list(vocab.categories)
    for key in ("prompt", "method", "model", "date", "notes"):
        assert doc[key]
    assert doc["prompt"].startswith("Given typical indoor scenes, estimate the likelihood")


def test_llm_priors_of_both_vocabularies_agree_on_shared_pairs():
    ai2, robo = load_vocabulary("ai2thor"), load_vocabulary("robothor")
    idx = [ai2.index(c) for c in robo.categories]
    np.testing.assert_array_equal(load_prior("llm", ai2)[np.ix_(idx, idx)], load_prior("llm", robo))


def test_llm_prior_carries_commonsense():
    vocab = load_vocabulary("ai2thor")
    A = load_prior("llm", vocab)
    a = lambda x, y: A[vocab.index(x), vocab.index(y)]
    assert a("RemoteControl", "Television") > a("RemoteControl", "StoveBurner")
    assert a("Pan", "StoveBurner") > a("Pan", "AlarmClock")


def test_json_prior_is_reordered_to_vocabulary_order(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"categories": ["C", "A", "B"],
                                "matrix": [[1, 0.2, 0.3], [0.2, 1, 0.5], [0.3, 0.5, 1]]}))
    A = load_prior(str(path), small_vocab("A", "B", "C"))
    np.testing.assert_allclose(A, [[1, 0.5, 0.2], [0.5, 1, 0.3], [0.2, 0.3, 1]])
    # A subset vocabulary takes the sub-matrix.
    np.testing.assert_allclose(load_prior(str(path), small_vocab("B", "C")), [[1, 0.3], [0.3, 1]])


@pytest.mark.parametrize("matrix, match", [
    ([[1, 0.2], [0.3, 1]], "symmetric"),
    ([[1, 1.5], [1.5, 1]], r"in \[0, 1\]"),
    ([[0.9, 0.2], [0.2, 1]], "diagonal 1"),
    ([[1, 0.2, 0.1], [0.2, 1, 0.1]], r"expected shape \(2, 2\)"),
    ([[1, float("nan")], [float("nan"), 1]], "finite"),
])
def test_json_prior_validation_names_file_and_expectation(tmp_path, matrix, match):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"categories": ["A", "B"], "matrix": matrix}))
    with pytest.raises(ValueError, match=match) as err:
        load_prior(str(path), small_vocab("A", "B"))
    assert "bad.json" in str(err.value)


def test_prior_file_errors(tmp_path):
    vocab = small_vocab("A", "B")
    np.save(tmp_path / "p.npy", np.eye(3))
    with pytest.raises(ValueError, match=r"p.npy.*expected shape \(2, 2\)"):
        load_prior(str(tmp_path / "p.npy"), vocab)
    np.save(tmp_path / "ok.npy", np.array([[1.0, 0.25], [0.25, 1.0]]))
    assert_prior(load_prior(str(tmp_path / "ok.npy"), vocab), 2)
    (tmp_path / "p.json").write_text(json.dumps({"categories": ["A", "X"], "matrix": [[1, 0], [0, 1]]}))
    with pytest.raises(ValueError, match=r"no rows for categories \['B'\]"):
        load_prior(str(tmp_path / "p.json"), vocab)
    (tmp_path / "m.json").write_text(json.dumps({"matrix": [[1]]}))
    with pytest.raises(ValueError, match="'categories' and 'matrix'"):
        load_prior(str(tmp_path / "m.json"), vocab)
    with pytest.raises(ValueError, match="no such file"):
        load_prior(str(tmp_path / "missing.json"), vocab)


def test_missing_cooccurrence_estimate_says_how_to_make_it(monkeypatch, tmp_path):
    monkeypatch.setattr(priors, "PRIOR_DIR", tmp_path)
    with pytest.raises(ValueError, match="python -m gmn.data.priors --data-dir"):
        load_prior("cooccurrence", load_vocabulary("ai2thor"))


@pytest.mark.parametrize("fraction", [0.1, 0.2, 0.3])
def test_corrupt_prior_changes_exactly_the_fraction_of_pairs(fraction):
    A = load_prior("llm", load_vocabulary("ai2thor"))
    B = corrupt_prior(A, fraction, seed=3)
    changed = np.triu(A != B, k=1).sum()
    assert changed == round(fraction * 231)  # 23, 46, 69 of the 231 pairs
    assert_prior(B, 22)
    np.testing.assert_array_equal(B, corrupt_prior(A, fraction, seed=3))
    assert not np.array_equal(B, corrupt_prior(A, fraction, seed=4))
    assert A[0, 1] == load_prior("llm", load_vocabulary("ai2thor"))[0, 1]  # input untouched


def test_corrupt_prior_bad_input():
    with pytest.raises(ValueError, match="fraction"):
        corrupt_prior(np.eye(3), 1.5, seed=0)
    with pytest.raises(ValueError, match="square"):
        corrupt_prior(np.ones((2, 3)), 0.1, seed=0)
    np.testing.assert_array_equal(corrupt_prior(np.eye(4), 0.0, seed=0), np.eye(4))


def test_relation_variance_is_the_variance_of_the_offdiagonal_row():
    A = np.array([[1.0, 0.2, 0.6], [0.2, 1.0, 0.2], [0.6, 0.2, 1.0]])
    rv = relation_variance(A)
    np.testing.assert_allclose(rv, [np.var([0.2, 0.6]), 0.0, np.var([0.6, 0.2])], atol=1e-7)
    assert rv.shape == (3,) and rv.dtype == np.float32
    with pytest.raises(ValueError, match="N >= 2"):
        relation_variance(np.ones((1, 1)))


def test_random_prior_is_symmetric_uniform_and_seeded():
    A = random_prior(22, seed=0)
    assert_prior(A, 22)
    np.testing.assert_array_equal(A, random_prior(22, seed=0))
    assert not np.array_equal(A, random_prior(22, seed=1))
    off = A[np.triu_indices(22, 1)]
    assert 0.35 < off.mean() < 0.65 and len(np.unique(off)) == 231


def write_scene(root, name, objects):
    (root / name).mkdir(parents=True)
    (root / name / "metadata.json").write_text(json.dumps({"objects": [
        {"objectId": f"{t}|{x}|{y}|{z}", "objectType": t, "position": {"x": x, "y": y, "z": z}}
        for t, (x, y, z) in objects]}))


def test_cooccurrence_prior_on_hand_written_scenes(tmp_path):
    vocab = small_vocab("Pan", "StoveBurner", "Television", "RemoteControl")
    write_scene(tmp_path, "FloorPlan1", [("Pan", (0, 1, 0)), ("StoveBurner", (0.5, 1, 0)), ("Fridge", (1, 0, 1))])
    write_scene(tmp_path, "FloorPlan2", [("Pan", (0, 1, 0)), ("StoveBurner", (9, 1, 0)),
                                         ("StoveBurner", (1, 1, 1))])  # the second burner is close
    write_scene(tmp_path, "FloorPlan3", [("StoveBurner", (0, 1, 0)), ("Television", (2, 1, 0))])
    write_scene(tmp_path, "FloorPlan201", [("Television", (0, 1, 0)), ("RemoteControl", (10, 0, 0))])
    # FloorPlan201 is not a training scene: its far-apart TV/remote must not enter the estimate.
    (tmp_path / "splits.json").write_text(json.dumps({"train": ["FloorPlan1", "FloorPlan2", "FloorPlan3"],
                                                      "val": ["FloorPlan201"]}))
    assert training_scenes(tmp_path) == ["FloorPlan1", "FloorPlan2", "FloorPlan3"]
    A = cooccurrence_prior(str(tmp_path), vocab, radius=3.0)
    assert_prior(A, 4)
    P, S, T, R = range(4)
    assert A[P, S] == pytest.approx(2 / 3)   # close in scenes 1 and 2; one of them in all 3
    assert A[S, T] == pytest.approx(1 / 3)   # close in scene 3 only
    assert A[P, T] == 0.0                    # never close (and never together)
    assert A[T, R] == 0.0                    # remote never seen in training
    assert cooccurrence_prior(str(tmp_path), vocab, radius=1.0)[S, T] == 0.0  # 2 m apart
    # All four scenes (explicit list) include the far TV/remote pair: still 0, but denominators grow.
    B = cooccurrence_prior(str(tmp_path), vocab, scenes=["FloorPlan1", "FloorPlan2", "FloorPlan3", "FloorPlan201"])
    assert B[S, T] == pytest.approx(1 / 4) and B[T, R] == 0.0


def test_training_scenes_without_splits_and_save_roundtrip(tmp_path):
    write_scene(tmp_path, "FloorPlan2", [("Pan", (0, 1, 0)), ("Pot", (0, 1, 1))])
    write_scene(tmp_path, "FloorPlan1", [("Pan", (0, 1, 0))])
    # Without splits.json the field's rule applies: k = 1..20 train, 21..30 val/test (excluded).
    write_scene(tmp_path, "FloorPlan21", [("Pan", (0, 1, 0)), ("Pot", (9, 9, 9))])
    write_scene(tmp_path, "FloorPlan10", [("Sink", (0, 1, 0))])
    assert training_scenes(tmp_path) == ["FloorPlan1", "FloorPlan2", "FloorPlan10"]
    vocab = small_vocab("Pot", "Pan")
    A = cooccurrence_prior(str(tmp_path), vocab)
    np.testing.assert_allclose(A, [[1, 0.5], [0.5, 1]])  # FloorPlan21's far-apart pair is not counted
    out = save_prior(tmp_path / "c.json", A, vocab, method="test")
    np.testing.assert_allclose(load_prior(str(out), small_vocab("Pan", "Pot")), [[1, 0.5], [0.5, 1]])
    with pytest.raises(ValueError, match="no splits.json and no training FloorPlan"):
        training_scenes(tmp_path / "FloorPlan1")


def test_cooccurrence_cli_writes_a_loadable_prior(tmp_path, monkeypatch):
    monkeypatch.setattr(priors, "PRIOR_DIR", tmp_path / "shipped")
    write_scene(tmp_path / "data", "FloorPlan1", [("Pan", (0, 1, 0)), ("StoveBurner", (0.5, 1, 0))])
    priors.main(["--data-dir", str(tmp_path / "data"), "--vocabulary", "ai2thor"])
    vocab = load_vocabulary("ai2thor")
    A = load_prior("cooccurrence", vocab)
    assert_prior(A, 22)
    assert A[vocab.index("Pan"), vocab.index("StoveBurner")] == 1.0


def test_bad_metadata_is_a_clear_error(tmp_path):
    (tmp_path / "FloorPlan1").mkdir()
    (tmp_path / "FloorPlan1" / "metadata.json").write_text(json.dumps({"objects": [{"objectType": "Pan"}]}))
    with pytest.raises(ValueError, match="object 0: expected 'objectType' and a 'position'"):
        cooccurrence_prior(str(tmp_path), small_vocab("Pan"))


def test_validate_prior_symmetrises_rounding():
    A = validate_prior(np.array([[1.0, 0.3], [0.3 + 1e-6, 1.0]]), "test")
    assert A[0, 1] == A[1, 0]
