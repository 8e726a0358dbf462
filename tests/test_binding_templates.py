"""The sink's binding templates (`Sdf.CopySpec` of one prim spec per shape, then the values)
author exactly what `author_binding` writes spec by spec from the same `BindingPlan`: the
same layer text, for every layout and interpolation."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd

import usdprobe  # noqa: F401  registers the schemas
from usdprobe.sink import binding as sink
from usdprobe.sink.binding import BindingValues

PROBES = ("/World/ProbeA", "/World/ProbeB")


def _bindings():
    rng = np.random.default_rng(3)
    n = 5
    varying = rng.random((n, 2))
    constant = np.tile([[0.25, 0.75]], (n, 1))
    cases = []
    for layout in ("packed", "slots", "both"):
        cases += [
            ("/World/Geo/a", PROBES, varying, rng.random(n), layout),
            ("/World/Geo/a2", PROBES, rng.random((n, 2)), rng.random(n), layout),  # a's shape
            ("/World/Geo/a3", PROBES, rng.random((n, 2)), rng.random(n), layout),  # copied again
            ("/World/Geo/b", PROBES, constant, np.full(n, 0.5), layout),
            ("/World/Geo/c", PROBES, constant, rng.random(n), layout),  # weights constant, sky not
            ("/World/Geo/c2", PROBES, constant * 0.5, rng.random(n), layout),
            ("/World/Geo/b2", PROBES, constant[:, ::-1], np.full(n, 0.125), layout),
            ("/World/Geo/d", PROBES[:1], varying[:, :1], np.zeros(n), layout),
            ("/World/Geo/e", (), np.zeros((n, 0)), np.ones(n), layout),
            ("/Top", PROBES, varying, rng.random(n), layout),  # a root prim
            ("/World/Geo/f", PROBES, varying[:0], np.zeros(0), layout),  # no points
        ]
    return cases


def _bake(use_templates: bool, monkeypatch, stale: bool = False) -> str:
    stage = Usd.Stage.CreateInMemory()
    paths = sorted({c[0] for c in _bindings()})
    for path in paths:
        stage.DefinePrim(path, "Mesh")
    if stale:  # binding primvars composed from a weaker layer: blocked by the bake
        weaker = stage.GetRootLayer()
        for path in paths:
            spec = weaker.GetPrimAtPath(path)
            for name in ("primvars:reflectionProbe:weight3", "primvars:reflectionProbe:weights"):
                Sdf.AttributeSpec(spec, name, Sdf.ValueTypeNames.FloatArray)
    writer = sink.BindingWriter()
    if not use_templates:
        monkeypatch.setattr(sink.BindingWriter, "LIMIT", 0)  # every shape authored directly
    texts = []
    for layout in ("packed", "slots", "both"):
        out = Sdf.Layer.CreateAnonymous(".usda")
        stage.GetSessionLayer().subLayerPaths.append(out.identifier)
        stage.SetEditTarget(out)
        with Sdf.ChangeBlock():
            for path, probes, weights, sky, case_layout in _bindings():
                if case_layout == layout:
                    writer.write(stage, BindingValues(path, probes, "urp", ((None, weights, sky),),
                                                       layout=layout))
        texts.append(out.ExportToString())
        stage.GetSessionLayer().subLayerPaths.remove(out.identifier)
    return "\n".join(texts)


@pytest.mark.parametrize("stale", [False, True])
def test_templates_write_the_same_layer_as_direct_authoring(monkeypatch, stale):
    with monkeypatch.context() as m:
        direct = _bake(False, m, stale)
    with monkeypatch.context() as m:
        copied = _bake(True, m, stale)
    assert "weightsTexture" in direct and "weight1" in direct
    assert copied == direct


def test_templates_return_the_interpolation_written(monkeypatch):
    stage = Usd.Stage.CreateInMemory()
    stage.DefinePrim("/A", "Mesh")
    stage.DefinePrim("/B", "Mesh")
    writer = sink.BindingWriter()
    w = np.array([[0.5, 0.5], [0.25, 0.75]])
    assert writer.write(stage, BindingValues("/A", PROBES, "urp",
                                             ((None, w, np.zeros(2)),))).interpolation == "vertex"
    assert writer.write(stage, BindingValues("/B", (), "urp", ((None, np.zeros((2, 0)),
                                                                np.ones(2)),))).interpolation == "none"
    assert stage.GetPrimAtPath("/A").GetAttribute(
        "primvars:reflectionProbe:weights").Get() == pytest.approx(w.reshape(-1))


def test_threads_keep_their_own_templates():
    """Dask workers may author in threads of one process: each bake (thread) copies from its
    own writer's template layer, and the layers equal a serial run's."""
    import threading

    def author(out: list) -> None:
        stage = Usd.Stage.CreateInMemory()
        writer = sink.BindingWriter()
        rng = np.random.default_rng(5)
        for i in range(200):
            stage.DefinePrim(f"/M{i}", "Mesh")
        for i in range(200):
            writer.write(stage, BindingValues(f"/M{i}", PROBES[: 1 + i % 2], "urp",
                                              ((None, rng.random((4, 1 + i % 2)), rng.random(4)),)))
        out.append(stage.GetRootLayer().ExportToString())

    serial: list = []
    author(serial)
    results: list = []
    threads = [threading.Thread(target=author, args=(results,)) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == serial * 3


def test_a_shape_gets_a_template_from_its_second_prim(monkeypatch):
    """A shape written once costs one direct authoring, not a template and a copy (a bake
    over thousands of probes has mostly shapes that come once)."""
    stage = Usd.Stage.CreateInMemory()
    writer = sink.BindingWriter()
    copies = []
    real_copy = Sdf.CopySpec
    monkeypatch.setattr(Sdf, "CopySpec", lambda *a: copies.append(a[3]) or real_copy(*a))
    rng = np.random.default_rng(9)
    for i in range(4):
        stage.DefinePrim(f"/M{i}", "Mesh")
    stage.SetEditTarget(stage.GetSessionLayer())  # fresh specs, as in a bake's output layer
    for i, probes in enumerate([PROBES, PROBES[:1], PROBES, PROBES]):
        writer.write(stage, BindingValues(f"/M{i}", probes, "urp",
                                          ((None, rng.random((3, len(probes))), rng.random(3)),)))
    assert len(writer._templates) == 1 and [str(p) for p in copies] == ["/M2", "/M3"]


def test_the_interpolation_returned_is_the_one_in_the_layer_for_every_copy():
    """The report lists what `BindingWriter.write` returns; a shape's 2nd and later prims are
    copied from its template, and what they return must still be what their layer holds."""
    from pxr import UsdGeom

    stage = Usd.Stage.CreateInMemory()
    for i in range(12):
        stage.DefinePrim(f"/M{i}", "Mesh")
    stage.SetEditTarget(stage.GetSessionLayer())  # fresh specs, as in a bake's output layer
    writer = sink.BindingWriter()
    constant = np.tile([[0.25, 0.5]], (4, 1))
    rng = np.random.default_rng(11)
    returned = {}
    for i in range(12):
        path = f"/M{i}"
        weights = constant * (1 + i % 3) / 4 if i % 2 else rng.random((4, 2)) / 2
        sky = np.full(4, 0.25) if i % 2 else rng.random(4) / 4
        for layout in ("packed",) if i < 6 else ("slots",):
            returned[path] = writer.write(stage, BindingValues(
                path, PROBES, "urp", ((None, weights, sky),), layout=layout)).interpolation
    assert writer._templates  # copies were made
    for path, interpolation in returned.items():
        prim = stage.GetPrimAtPath(path)
        name = "weights" if int(path[2:]) < 6 else "weight1"
        primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(f"reflectionProbe:{name}")
        assert primvar.GetInterpolation() == interpolation, path
        assert interpolation == ("constant" if int(path[2:]) % 2 else "vertex")
