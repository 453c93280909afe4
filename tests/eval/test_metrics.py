import pytest

from gmn.eval.metrics import mean_std, spl, summarize


def ep(success, L, P, room="kitchen", target="Bowl"):
    return {"success": success, "shortest_path_length": L, "path_length": P, "room_type": room, "target_name": target}


def test_spl_definition():
    assert spl(True, 5, 5) == 1.0
    assert spl(True, 5, 10) == 0.5
    assert spl(False, 5, 5) == 0.0
    # P < L cannot happen in a correct env; SPL is then capped at 1, never above.
    assert spl(True, 5, 3) == 1.0
    with pytest.raises(ValueError):
        spl(True, 0, 3)


def test_buckets_and_groups():
    eps = [ep(True, 3, 3), ep(True, 6, 12, room="bedroom", target="Book"), ep(False, 12, 30), ep(True, 21, 21)]
    s = summarize(eps)
    assert s["overall"]["ALL"] == {"SR": 75.0, "SPL": pytest.approx(100 * (1 + 0.5 + 0 + 1) / 4), "n": 4}
    assert s["overall"]["L>=5"]["n"] == 3
    assert s["overall"]["L>=10"]["n"] == 2 and s["overall"]["L>=10"]["SR"] == 50.0
    assert s["overall"]["L>=20"]["n"] == 1
    assert s["room_type"]["bedroom"]["ALL"]["SPL"] == 50.0
    assert s["target"]["Book"]["ALL"]["n"] == 1
    # An empty bucket reports no number rather than a made-up 0.
    assert s["room_type"]["bedroom"]["L>=10"] == {"SR": None, "SPL": None, "n": 0}


def test_mean_std_over_runs():
    m, s = mean_std([80.0, 82.0, 84.0])
    assert m == 82.0 and s == pytest.approx(2.0)
    assert mean_std([None, None]) == (None, None)
    assert mean_std([5.0]) == (5.0, 0.0)
