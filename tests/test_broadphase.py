"""The probe grid finds exactly the probes a brute-force AABB scan finds."""

from __future__ import annotations

import numpy as np
import pytest

from usdprobe.core.broadphase import ProbeGrid
from usdprobe.core.selection import ProbeSet
from usdprobe.core.volumes import probe_volume


def _volumes(rng, count, spread=100.0):
    volumes = []
    for i in range(count):
        m = np.eye(4)
        m[3, :3] = rng.uniform(0, spread, 3)
        size = rng.uniform(0.5, 8, 3) if i % 10 else rng.uniform(40, 90, 3)  # some huge ones
        volume, _ = probe_volume(f"/P{i:04d}", m, size, (0, 0, 0), 1, 1.0)
        volumes.append(volume)
    return tuple(volumes)


def _brute(volumes, lo, hi):
    return [i for i, v in enumerate(volumes)
            if np.all(v.world_lo <= hi) and np.all(v.world_hi >= lo)]


@pytest.mark.parametrize("count", [5, 40, 500])
def test_grid_queries_equal_a_full_scan(count):
    rng = np.random.default_rng(count)
    volumes = _volumes(rng, count)
    probes = ProbeSet(volumes)
    for _ in range(300):
        lo = rng.uniform(-20, 120, 3)
        hi = lo + rng.exponential(3, 3) * (rng.random() < 0.9) + rng.exponential(60, 3) * (
            rng.random() < 0.05)
        assert probes.overlapping(lo, hi) == _brute(volumes, lo, hi)


def test_touching_boxes_count_and_far_queries_find_nothing():
    rng = np.random.default_rng(1)
    volumes = _volumes(rng, 64)
    probes = ProbeSet(volumes)
    v = volumes[3]
    # A point query exactly on the box's max corner: closed intervals meet.
    assert 3 in probes.overlapping(v.world_hi, v.world_hi)
    assert probes.overlapping(np.full(3, 1e6), np.full(3, 1e6 + 1)) == []


def test_large_probes_are_always_candidates_and_small_sets_scan():
    lo = np.array([[0, 0, 0]] * 40 + [[-500, -500, -500]], float)
    hi = np.array([[1, 1, 1]] * 40 + [[500, 500, 500]], float)
    grid = ProbeGrid(lo, hi)
    assert grid.enabled and list(grid.large) == [40]
    assert 40 in grid.candidates(np.full(3, 300.0), np.full(3, 301.0))
    assert ProbeGrid(lo[:5], hi[:5]).candidates(lo[0], hi[0]) is None  # too few: plain scan
