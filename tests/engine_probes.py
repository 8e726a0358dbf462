"""Probes for the SPEC §9 engine-rule tests, built the way the bake builds them."""

from __future__ import annotations

import numpy as np

from usdprobe.core.probe_fields import ProbeFields
from usdprobe.core.rules import get_rule
from usdprobe.core.selection import ProbeSet
from usdprobe.core.surface import Surface
from usdprobe.core.volumes import probe_volume


def matrix(centre=(0, 0, 0), rotate_z=0.0, scale=(1, 1, 1)) -> np.ndarray:
    """Row-vector 4×4: scale, then a rotation about +Z by ``rotate_z`` degrees, then translate."""
    c, s = np.cos(np.radians(rotate_z)), np.sin(np.radians(rotate_z))
    m = np.eye(4)
    m[:3, :3] = np.diag(scale) @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    m[3, :3] = centre
    return m


def probe(path="/P", centre=(0, 0, 0), size=(10, 10, 10), bd=1.0, importance=1, *,
          offset=(0, 0, 0), rotate_z=0.0, scale=(1, 1, 1), m=None, **extra):
    """A probe volume with its §9 fields (``extra``: shape, radius, blend_positive, ...)."""
    m = matrix(centre, rotate_z, scale) if m is None else m
    fields = ProbeFields(m, size, offset, float(bd), **extra)
    v, issue = probe_volume(path, m, fields.urp_box_size(), offset, importance, bd,
                            fields=fields)
    assert v is not None, issue
    return v


def bake_points(rule: str, points, volumes, max_probes=None):
    """(bound paths, weights (n, k), sky (n,)) of one prim made of ``points``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    surface = Surface("/Mesh", points, np.zeros((0, 3), np.int64))
    probes = ProbeSet(tuple(volumes))
    r = get_rule(rule)
    chosen = r.select(surface, probes, max_probes).chosen
    w, sky = r.weigh(points, [probes.volumes[i] for i in chosen])
    return [probes.volumes[i].path for i in chosen], w, sky


def by_path(rule: str, points, volumes, max_probes=None):
    """{path: weights (n,)} and sky (n,); probes not bound weigh 0."""
    paths, w, sky = bake_points(rule, points, volumes, max_probes)
    out = {v.path: np.zeros(len(sky)) for v in volumes}
    for slot, path in enumerate(paths):
        out[path] = w[:, slot]
    return out, sky
