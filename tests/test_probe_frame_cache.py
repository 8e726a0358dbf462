"""The engines' probe frames are split once per matrix, read-only, and equal the split itself."""

from __future__ import annotations

import numpy as np
import pytest

from usdprobe.core.engines import mapping


def test_one_frame_per_matrix_equal_to_the_split():
    m = np.eye(4)
    m[:3, :3] = [[0, 2, 0], [-2, 0, 0], [0, 0, 0.5]]
    m[3, :3] = [1, 2, 3]
    first, again = mapping.probe_frame(m), mapping.probe_frame(m.copy())
    assert first is again
    direct = mapping._split(m.copy())
    for name in ("translation", "rows", "axes", "scale"):
        np.testing.assert_array_equal(getattr(first, name), getattr(direct, name))
        with pytest.raises(ValueError):
            getattr(first, name)[0] = 7.0  # shared by every engine: never written
    assert np.array_equal(first.scale, [2, 2, 0.5]) and not first.sheared
    m[3, 0] = 5.0  # a caller's later edit neither changes the cached frame nor finds it
    assert mapping.probe_frame(m) is not first and first.translation[0] == 1.0
    sheared = np.eye(4)
    sheared[1, 0] = 0.5
    assert mapping.probe_frame(sheared).sheared
