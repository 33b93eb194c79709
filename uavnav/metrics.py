"""The metrics, defined once and used by every world, the trainer, ``uavnav eval`` and the GCS.

- collision event: a pair of agents closer than the collision distance, counted once per contact
  (when the pair goes from apart to touching), never an agent with itself;
- success: every agent within the reach radius of its own target at the end of the episode;
- collisions per 1000 episodes: collision events summed over episodes, times 1000 / episodes;
- minimum separation: the smallest pairwise distance seen in an episode;
- mean episode reward: the per-agent reward summed over an episode, averaged over agents and episodes.
"""

import functools

import numpy as np


def pair_distances(pos: np.ndarray) -> np.ndarray:
    """Distances (..., N, N) between every pair of agents; the diagonal is +inf."""
    delta = pos[..., :, None, :] - pos[..., None, :, :]
    dist = np.sqrt(np.einsum("...k,...k->...", delta, delta))  # faster than np.linalg.norm
    n = pos.shape[-2]
    dist.reshape(*dist.shape[:-2], n * n)[..., :: n + 1] = np.inf  # the diagonal, through a view
    return dist


def contacts(pos: np.ndarray, collision_distance: float) -> np.ndarray:
    """Boolean (..., N, N) upper-triangular matrix of pairs i < j closer than ``collision_distance``."""
    return contacts_from_distances(pair_distances(pos), collision_distance)


def contacts_from_distances(distances: np.ndarray, collision_distance: float) -> np.ndarray:
    """:func:`contacts` from pair distances (..., N, N) already computed by :func:`pair_distances`."""
    return (distances < collision_distance) & _upper_pairs(distances.shape[-1])


@functools.cache
def _upper_pairs(n: int) -> np.ndarray:
    mask = np.triu(np.ones((n, n), dtype=bool), k=1)
    mask.flags.writeable = False
    return mask


def new_contact_events(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Number of pairs (...) that touch now and did not touch one step earlier."""
    return np.sum(current & ~previous, axis=(-2, -1))


def min_separation(pos: np.ndarray) -> np.ndarray:
    """Smallest pairwise distance (...) among N agents."""
    return np.min(pair_distances(pos), axis=(-2, -1))


def success(final_distances_to_target: np.ndarray, reach_radius: float) -> np.ndarray:
    """True (...) where every agent ends within ``reach_radius`` of its own target."""
    return np.all(final_distances_to_target <= reach_radius, axis=-1)


def collisions_per_1000_episodes(collision_events: int, episodes: int) -> float:
    return 1000.0 * collision_events / max(episodes, 1)
