"""Node orders: target last, follows the affinity column, inverse restores, top-k, random, degree."""

import torch

from gmn.models.ordering import (degree_rank, permute_nodes, random_rank, rank_to_order, stable_rank,
                                 target_rank)


def _affinity(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    a = torch.rand(n, n, generator=g)
    return (a + a.t()) / 2


def test_stable_rank_equals_stable_argsort():
    torch.manual_seed(0)
    key = torch.randint(0, 4, (5, 9)).float()  # many ties
    order = rank_to_order(stable_rank(key))
    torch.testing.assert_close(order, torch.argsort(key, dim=-1, stable=True))


def test_target_order_follows_affinity_column_and_target_is_last():
    n = 8
    a = _affinity(n)
    target = torch.tensor([0, 3, 7])
    order = rank_to_order(target_rank(a, target))
    for b, t in enumerate(target.tolist()):
        assert order[b, -1] == t
        h = a[order[b, :-1], t]
        assert (h[1:] >= h[:-1]).all()  # ascending relevance, least relevant first
        assert sorted(order[b].tolist()) == list(range(n))


def test_inverse_restores_original_order():
    torch.manual_seed(2)
    n = 7
    rank = target_rank(_affinity(n, 3), torch.tensor([1, 5]))
    order = rank_to_order(rank)
    x = torch.randn(2, n, 4)
    sorted_x = permute_nodes(x, order)
    for b in range(2):
        torch.testing.assert_close(sorted_x[b], x[b, order[b]])
    torch.testing.assert_close(permute_nodes(sorted_x, rank), x)


def test_top_k_orders_only_k_plus_target_at_the_end():
    n, k = 10, 3
    a = _affinity(n, 4)
    t = 6
    order = rank_to_order(target_rank(a, torch.tensor([t]), top_k=k))[0].tolist()
    col = a[:, t].clone()
    col[t] = -1
    top = torch.topk(col, k).indices.tolist()
    tail = order[-(k + 1):]
    assert tail[-1] == t
    assert sorted(tail[:-1]) == sorted(top)
    assert [a[i, t] for i in tail[:-1]] == sorted(a[i, t] for i in tail[:-1])  # ascending among the top
    rest = order[: n - k - 1]
    assert rest == sorted(set(range(n)) - set(top) - {t})  # index order before them
    # k >= N-1 is the full order
    assert torch.equal(target_rank(a, torch.tensor([t]), top_k=n - 1), target_rank(a, torch.tensor([t])))


def test_random_order_fresh_in_training_fixed_in_eval():
    n = 12
    keys = torch.rand(n, generator=torch.Generator().manual_seed(0))
    torch.manual_seed(0)
    r1, r2 = random_rank(4, n, True, keys), random_rank(4, n, True, keys)
    assert not torch.equal(r1, r2)
    for r in (r1, r2):
        assert (r.sort(-1).values == torch.arange(n)).all()  # permutations
    e1, e2 = random_rank(4, n, False, keys), random_rank(4, n, False, keys)
    assert torch.equal(e1, e2) and torch.equal(e1[0], e1[3])


def test_degree_order_weighted_degree_target_last():
    n = 6
    a = _affinity(n, 5)
    mask = torch.tensor([[1.0, 1, 0, 1, 1, 0]])
    order = rank_to_order(degree_rank(a, torch.tensor([1]), mask))[0].tolist()
    assert order[-1] == 1
    assert order[:2] == [2, 5]  # unobserved nodes have degree 0: first, index order
    deg = {i: sum(float(a[i, j]) for j in (0, 1, 3, 4) if j != i) for i in (0, 3, 4)}
    assert order[2:5] == sorted(deg, key=deg.get)
