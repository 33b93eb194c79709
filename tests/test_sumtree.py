"""The sum-tree behind prioritized replay: totals, updates and proportional sampling."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.marl.sumtree import SumTree

priorities_lists = st.lists(st.floats(min_value=0.0, max_value=100.0), min_size=1, max_size=40)


@given(priorities_lists)
def test_total_and_leaves_match_what_was_set(priorities: list[float]) -> None:
    tree = SumTree(len(priorities))
    tree.update(np.arange(len(priorities)), np.array(priorities))
    assert np.isclose(tree.total, sum(priorities))
    np.testing.assert_allclose(tree.get(np.arange(len(priorities))), priorities)


@given(priorities_lists, st.data())
def test_updates_are_kept_and_last_write_wins(priorities: list[float], data: st.DataObject) -> None:
    n = len(priorities)
    tree = SumTree(n)
    tree.update(np.arange(n), np.array(priorities))
    expected = np.array(priorities)
    for _ in range(3):
        slots = data.draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=10))
        values = data.draw(st.lists(st.floats(0.0, 50.0), min_size=len(slots), max_size=len(slots)))
        tree.update(np.array(slots), np.array(values))
        for slot, value in zip(slots, values, strict=True):
            expected[slot] = value
    np.testing.assert_allclose(tree.get(np.arange(n)), expected)
    assert np.isclose(tree.total, expected.sum())


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(min_value=0.0, max_value=10.0), min_size=2, max_size=20), st.integers(0, 2**31))
def test_sampling_is_proportional_to_priority(priorities: list[float], seed: int) -> None:
    p = np.array(priorities)
    if p.sum() < 1e-3:
        p[0] = 1.0
    tree = SumTree(len(p))
    tree.update(np.arange(len(p)), p)
    draws = 20_000
    counts = np.bincount(tree.sample(draws, np.random.default_rng(seed)), minlength=len(p))
    expected = p / p.sum()
    assert counts[p == 0].sum() == 0  # zero priority is never drawn
    # binomial standard error, 5 sigma, plus the stratification's discreteness
    tolerance = 5 * np.sqrt(expected * (1 - expected) / draws) + 1e-3
    np.testing.assert_array_less(np.abs(counts / draws - expected), tolerance)


def test_find_maps_cumulative_values_to_slots() -> None:
    tree = SumTree(4)
    tree.update(np.arange(4), np.array([1.0, 0.0, 2.0, 1.0]))
    np.testing.assert_array_equal(tree.find(np.array([0.0, 0.99, 1.0, 2.99, 3.0, 3.99])), [0, 0, 2, 2, 3, 3])
