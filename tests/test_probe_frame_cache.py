"""An engine's probe frame: t, the rows of M, the unit axes Rᵢ and the scales sᵢ (SPEC §9);
a zero scale or a shear makes it sheared."""

from __future__ import annotations

import numpy as np

from usdprobe.core.engines import mapping


def test_the_frame_splits_translation_axes_and_scale():
    m = np.eye(4)
    m[:3, :3] = [[0, 2, 0], [-2, 0, 0], [0, 0, 0.5]]
    m[3, :3] = [1, 2, 3]
    frame = mapping.probe_frame(m)
    assert frame.translation.tolist() == [1, 2, 3]
    assert frame.scale.tolist() == [2, 2, 0.5] and not frame.sheared
    np.testing.assert_array_equal(frame.axes, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    m[3, 0] = 5.0  # the frame holds its own copy
    assert frame.translation[0] == 1.0
    sheared = np.eye(4)
    sheared[1, 0] = 0.5
    assert mapping.probe_frame(sheared).sheared
    flat = np.eye(4)
    flat[2, 2] = 0.0
    assert mapping.probe_frame(flat).sheared
