"""Probe volumes for the kernel tests, built the way the bake builds them."""

from __future__ import annotations

import numpy as np

from usdprobe.core.volumes import probe_volume


def box(lo, hi, bd=1.0, importance=1, path="/P"):
    """Axis-aligned probe over [lo, hi]: identity matrix translated to the centre."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = np.eye(4)
    m[3, :3] = (lo + hi) / 2
    v, issue = probe_volume(path, m, hi - lo, (0, 0, 0), importance, bd)
    assert issue is None
    return v
