"""`usdprobe inspect` on the sample room: numbers against hand-computed volumes and areas.

World boxes are those listed in samples/README.md. The floor is the plane y = 0 from
(−5, 0, −4) to (5, 0, 4), so its area inside a box is the overlap rectangle of the box's
x and z ranges with [−5, 5] × [−4, 4] (every box here spans y = 0).
"""

from __future__ import annotations

import json

import pytest
from pxr import Usd

from tests.conftest import SAMPLES
from usdprobe.bake.options import BakeOptions
from usdprobe.cli.app import main
from usdprobe.errors import UsageError
from usdprobe.preview.explain import explain_prim

ROOM = str(SAMPLES / "room.usda")

VOLUMES = {  # product of the world box sizes (samples/README.md)
    "/World/Probes/Room": 10.4 * 5 * 8.4,
    "/World/Probes/Left": 5.8 * 4 * 8.4,
    "/World/Probes/Right": 5.8 * 4 * 8.4,
    "/World/Probes/Table": 2.4 * 1.6 * 1.4,
    "/World/Probes/Cabinet": 1.4 * 1.6 * 1.2,
}


@pytest.fixture(scope="module")
def stage():
    return Usd.Stage.Open(ROOM)


def _by_probe(explanation):
    return {c.probe: c for c in explanation.candidates}


def test_floor_numbers_and_ranking(stage):
    e = explain_prim(stage, "/World/Room/Floor")
    c = _by_probe(e)
    assert [x.probe for x in e.candidates] == ["/World/Probes/Table", "/World/Probes/Left",
                                               "/World/Probes/Right", "/World/Probes/Room"]
    for path, cand in c.items():
        assert cand.volume == pytest.approx(VOLUMES[path], rel=1e-6)  # boxSize is float3
    # overlap rectangles of each box's x/z range with the floor
    assert c["/World/Probes/Table"].area_inside == pytest.approx((1.65 + 0.75) * (1.2 + 0.2))  # 3.36
    assert c["/World/Probes/Left"].area_inside == pytest.approx((0.6 + 5) * 8)  # 44.8
    assert c["/World/Probes/Right"].area_inside == pytest.approx((5 + 0.6) * 8)  # 44.8
    assert c["/World/Probes/Room"].area_inside == pytest.approx(80.0)
    assert e.prim_area == pytest.approx(80.0)
    assert [x.rank for x in e.candidates] == [1, 2, 3, 4]
    assert [x.selected for x in e.candidates] == [True, True, False, False]
    assert [x.slot for x in e.candidates] == [0, 1, None, None]
    assert [x.decided_by for x in e.candidates] == ["importance", "path", "volume", "-"]
    assert c["/World/Probes/Left"].reason.startswith("tie on importance, volume and area; path")


def test_walls_and_ceiling(stage):
    wall = _by_probe(explain_prim(stage, "/World/Room/WallLeft"))  # x = −5, 8 × 3
    assert set(wall) == {"/World/Probes/Left", "/World/Probes/Room"}
    assert wall["/World/Probes/Left"].area_inside == pytest.approx(24.0)
    assert wall["/World/Probes/Left"].decided_by == "volume"
    ceiling = explain_prim(stage, "/World/Room/Ceiling")  # y = 3, inside Left/Right (y ≤ 3.5)
    c = _by_probe(ceiling)
    assert c["/World/Probes/Left"].area_inside == pytest.approx(44.8)
    assert c["/World/Probes/Right"].area_inside == pytest.approx(44.8)
    assert [x.probe for x in ceiling.candidates if x.selected] == ["/World/Probes/Left",
                                                                   "/World/Probes/Right"]
    back = _by_probe(explain_prim(stage, "/World/Room/WallBack"))  # z = −4, 10 × 3
    # Cabinet box x [3.75, 5.15] ∩ [−5, 5], y [0.8, 2.4] ∩ [0, 3]
    assert back["/World/Probes/Cabinet"].area_inside == pytest.approx((5 - 3.75) * (2.4 - 0.8))
    assert back["/World/Probes/Cabinet"].volume == pytest.approx(VOLUMES["/World/Probes/Cabinet"])


def test_area_decides_the_table(stage):
    e = explain_prim(stage, "/World/Props/Table/Geom")
    c = _by_probe(e)
    right = c["/World/Probes/Right"]
    # the table (x ∈ [−0.55, 1.45]) lies wholly inside Right (x ≥ −0.6)
    assert right.area_inside == pytest.approx(e.prim_area)
    assert right.rank == 2 and right.selected and right.decided_by == "area"
    assert right.reason.startswith("tie on importance and volume; area ")
    assert c["/World/Probes/Left"].area_inside < right.area_inside
    assert "tie on importance and volume; area" in e.to_text()


def test_forward_plus_order_and_weights(stage):
    e = explain_prim(stage, "/World/Room/Floor", BakeOptions(rule="urp-forward-plus"))
    assert [x.probe for x in e.candidates] == ["/World/Probes/Table", "/World/Probes/Left",
                                               "/World/Probes/Right", "/World/Probes/Room"]
    assert [x.slot for x in e.candidates] == [0, 1, 2, 3]
    assert [x.decided_by for x in e.candidates] == ["importance", "path", "diagonal", "-"]
    assert all(x.max_weight > 0 for x in e.candidates)
    # Room reaches the floor's corners at a = 0.2 (its box extends 1 below the floor)
    assert e.candidates[-1].max_weight == pytest.approx(0.2)


def test_json_cli(capsys):
    assert main(["inspect", ROOM, "--prim", "/World/Room/WallRight", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"prim", "rule", "rotation", "candidates"} <= set(data)
    assert data["rule"] == "urp" and data["rotation"] == "ignore"
    first = data["candidates"][0]
    assert {"probe", "importance", "volume", "areaInside", "rank", "selected"} <= set(first)
    assert first["probe"] == "/World/Probes/Cabinet" and first["rank"] == 1 and first["selected"]
    # Cabinet box y [0.8, 2.4], z [−4.1, −2.9] on the wall x = 5 (z ∈ [−4, 4], y ∈ [0, 3])
    assert first["areaInside"] == pytest.approx((2.4 - 0.8) * (-2.9 + 4))


def test_unknown_prim_is_a_usage_error(capsys, stage):
    assert main(["inspect", ROOM, "--prim", "/World/NoSuchPrim"]) == 2
    err = capsys.readouterr().err
    assert "/World/NoSuchPrim" in err and err.count("\n") == 1
    with pytest.raises(UsageError, match="/World/Probes"):
        explain_prim(stage, "/World/Probes")
