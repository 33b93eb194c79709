"""The shared metric definitions."""

import numpy as np

from uavnav.metrics import (
    collisions_per_1000_episodes,
    contacts,
    min_separation,
    new_contact_events,
    pair_distances,
    success,
)


def test_pair_distances_exclude_self() -> None:
    d = pair_distances(np.array([[0.0, 0.0], [3.0, 4.0]]))
    assert np.isinf(d[0, 0]) and d[0, 1] == 5.0


def test_a_contact_is_counted_once_while_it_lasts() -> None:
    apart = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    touching = np.array([[0.0, 0.0], [0.05, 0.0], [5.0, 5.0]])
    sequence = [apart, touching, touching, touching, apart, touching]
    events = 0
    previous = contacts(sequence[0], 0.1)
    for pos in sequence[1:]:
        current = contacts(pos, 0.1)
        events += int(new_contact_events(previous, current))
        previous = current
    assert events == 2


def test_success_needs_every_agent() -> None:
    assert success(np.array([0.01, 0.02]), 0.05)
    assert not success(np.array([0.01, 0.2]), 0.05)


def test_min_separation_and_rate() -> None:
    assert min_separation(np.array([[0.0, 0.0], [0.0, 2.0], [0.0, 2.5]])) == 0.5
    assert collisions_per_1000_episodes(3, 1000) == 3.0
