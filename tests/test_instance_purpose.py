"""Purpose inside native instances (issue 26 item 2): a prototype's meshes are renderable by
the purpose USD computes on their instance proxies (`ComputePurpose` on the proxy path), as the
same hierarchy uninstanced is baked — a mesh's own authored purpose beats the one it would
inherit, so render geometry under a guide parent (or a guide instance root) draws.

Hand-derived scene: two hard-edged probes (blend 0: weight 1 inside, faces included),
P around x ∈ [−1, 3] and Q around x ∈ [9, 13] (both y ∈ [−1, 1], z ∈ [−1, 4]).

* </Inner>: Render (purpose render), the square x ∈ [10, 12], z ∈ [0, 1] (area 2, in Q);
  Inherits (no purpose), x ∈ [1, 2], z ∈ [0, 3] (area 3, in P).
* </Proto>: Plain (no purpose), x ∈ [0, 1], z ∈ [0, 1] (area 1, in P), and Guide (purpose
  guide) holding Nested, an instance of </Inner>.
* /World/Inst, an instance of </Proto>: on the proxy paths Plain is default, Guide/Nested/Render
  is render (its own), Guide/Nested/Inherits is guide (from Guide). Rendered: Plain (P = 1)
  and Render (Q = 1): area-weighted mean P = 1/3, Q = 2/3, sky 0. (Dropping the nested
  instance gives P = 1; judging Inner alone counts Inherits: P = 2/3, Q = 1/3.)
* /World/GuideRoot, an instance of </Inner> with purpose guide: Render draws (Q = 1),
  Inherits is guide: mean Q = 1, sky 0 — bound, not skipped as a guide prim.
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd
from scenes import weights_of

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.core.area import area_weighted_mean


def _square(name: str, x0: float, x1: float, z1: float, purpose: str | None = None) -> str:
    authored = f'uniform token purpose = "{purpose}"' if purpose else ""
    return f"""
    def Mesh "{name}"
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({x0}, 0, 0), ({x1}, 0, 0), ({x1}, 0, {z1}), ({x0}, 0, {z1})]
        uniform token subdivisionScheme = "none"
        {authored}
    }}"""


def _probe(name: str, x: float) -> str:
    return f"""
        def Xform "{name}" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {{
            float3 reflectionProbe:boxSize = (4, 2, 5)
            float reflectionProbe:blendDistance = 0
            double3 xformOp:translate = ({x}, 0, 1.5)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }}"""


SCENE = f"""#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

class "Inner"
{{{_square("Render", 10, 12, 1, "render")}{_square("Inherits", 1, 2, 3)}
}}

class "Proto"
{{{_square("Plain", 0, 1, 1)}
    def Xform "Guide"
    {{
        uniform token purpose = "guide"
        def Xform "Nested" (instanceable = true
                            references = </Inner>)
        {{
        }}
    }}
}}

def Xform "World"
{{
    def Xform "Inst" (instanceable = true
                      references = </Proto>)
    {{
    }}
    def Xform "GuideRoot" (instanceable = true
                           references = </Inner>)
    {{
        uniform token purpose = "guide"
    }}
    def Scope "Probes"
    {{{_probe("P", 1)}{_probe("Q", 11)}
    }}
}}
"""

P, Q = "/World/Probes/P", "/World/Probes/Q"


@pytest.fixture
def scene(tmp_path):
    (tmp_path / "scene.usda").write_text(SCENE)
    return tmp_path / "scene.usda"


def _bake(path, **options) -> tuple[Usd.Stage, object]:
    layer = Sdf.Layer.CreateAnonymous("out.usda")
    layer.subLayerPaths.append(str(path))
    stage = Usd.Stage.Open(layer)
    return stage, bake_stage(stage, BakeOptions(**options))


def _by_probe(prim) -> tuple[dict[str, float], float]:
    targets, w, sky = weights_of(prim)
    assert len(sky) == 1
    return {t: float(w[0, i]) for i, t in enumerate(targets)}, float(sky[0])


def test_nested_instance_under_a_guide_parent_counts_its_render_meshes(scene):
    stage, report = _bake(scene)
    assert stage.GetPrimAtPath("/World/Inst").IsInstance()
    weights, sky = _by_probe(stage.GetPrimAtPath("/World/Inst"))
    assert weights == pytest.approx({P: 1 / 3, Q: 2 / 3}, abs=1e-6)
    assert sky == pytest.approx(0, abs=1e-6)
    assert "/World/Inst" in {p.path for p in report.baked}


def test_guide_instance_root_with_render_descendants_is_bound(scene):
    stage, report = _bake(scene)
    assert "/World/GuideRoot" not in {n.path for n in report.skipped}
    weights, sky = _by_probe(stage.GetPrimAtPath("/World/GuideRoot"))
    assert weights == pytest.approx({Q: 1.0}, abs=1e-6)
    assert sky == pytest.approx(0, abs=1e-6)


def _mean_of_uninstanced(stage: Usd.Stage, meshes: list[str]) -> dict[str, float]:
    """The area-weighted mean (SPEC §5) over per-point bindings of ``meshes``, by probe."""
    points, triangles, rows, probes, offset = [], [], [], [P, Q], 0
    for path in meshes:
        prim = stage.GetPrimAtPath(path)
        targets, w, sky = weights_of(prim)
        p = np.array(prim.GetAttribute("points").Get(), float)
        full = np.zeros((len(p), 3))
        for i, t in enumerate(targets):
            full[:, probes.index(t)] = w[:, i]
        full[:, 2] = sky
        points.append(p)
        triangles.append(np.array([[0, 1, 2], [0, 2, 3]]) + offset)
        rows.append(full)
        offset += len(p)
    mean = area_weighted_mean(np.concatenate(rows), np.concatenate(points), np.concatenate(triangles))
    return {P: mean[0], Q: mean[1], "sky": mean[2]}


def test_instanced_and_uninstanced_give_the_same_mean(scene):
    instanced, _ = _bake(scene)
    flat, report = _bake(scene, instancing="uninstance")
    skipped = {n.path: n.reason for n in report.skipped}
    # Uninstanced, the walk judges each mesh by ComputePurpose: the same meshes render.
    assert skipped["/World/Inst/Guide/Nested/Inherits"].startswith("purpose is guide")
    assert skipped["/World/GuideRoot/Inherits"].startswith("purpose is guide")
    for root, meshes in [("/World/Inst", ["/World/Inst/Plain", "/World/Inst/Guide/Nested/Render"]),
                         ("/World/GuideRoot", ["/World/GuideRoot/Render"])]:
        weights, sky = _by_probe(instanced.GetPrimAtPath(root))
        mean = _mean_of_uninstanced(flat, meshes)
        assert sky == pytest.approx(mean["sky"], abs=1e-6)
        for probe in (P, Q):
            assert weights.get(probe, 0.0) == pytest.approx(mean[probe], abs=1e-6), (root, probe)


def test_one_prototype_two_purposes_above_it(scene, tmp_path):
    # Two instances of </Inner> share one prototype; above one of them a render purpose is
    # authored on a parent, above the other a guide one on the instance root: Inherits draws
    # under the first only (P and Q by area 3 : 2), Render under both.
    text = SCENE.replace('    def Scope "Probes"', '''    def Xform "RenderGroup"
    {
        uniform token purpose = "render"
        def Xform "Inner" (instanceable = true
                           references = </Inner>)
        {
        }
    }
    def Scope "Probes"''')
    path = tmp_path / "two.usda"
    path.write_text(text)
    stage, _ = _bake(path)
    assert stage.GetPrimAtPath("/World/RenderGroup/Inner").GetPrototype() == \
        stage.GetPrimAtPath("/World/GuideRoot").GetPrototype()
    weights, _ = _by_probe(stage.GetPrimAtPath("/World/RenderGroup/Inner"))
    assert weights == pytest.approx({P: 3 / 5, Q: 2 / 5}, abs=1e-6)
    weights, _ = _by_probe(stage.GetPrimAtPath("/World/GuideRoot"))
    assert weights == pytest.approx({Q: 1.0}, abs=1e-6)
