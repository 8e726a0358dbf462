"""The usdprobe codeless schemas against real USD: fallbacks, types, registration timing.

Registration is process-wide and happens once, so every "what if" about timing runs in a
child interpreter; this process imports usdprobe first (before any typed prim exists).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from pxr import Gf, Plug, Sdf, Tf, Usd, UsdGeom

import usdprobe  # conftest.py imports it first: registered before any typed prim exists
from usdprobe import plugin, schema_gen
from usdprobe.errors import RegistrationError, UsdProbeError

REPO_ROOT = Path(__file__).resolve().parent.parent
CHECKOUT_PLUGINFO = REPO_ROOT / "plugInfo"

# SPEC §2, ReflectionProbeAPI: property -> (type name, fallback)
PROBE_PROPERTIES = {
    "reflectionProbe:importance": ("int", 1),
    "reflectionProbe:blendDistance": ("float", 1.0),
    "reflectionProbe:boxSize": ("float3", Gf.Vec3f(10, 10, 10)),
    "reflectionProbe:boxOffset": ("float3", Gf.Vec3f(0, 0, 0)),
    "reflectionProbe:boxProjection": ("bool", False),
    "reflectionProbe:intensity": ("float", 1.0),
    "reflectionProbe:cubemap": ("asset", None),
}

# SPEC §9, ReflectionProbeAPI's engine-rule properties: property -> (type, fallback, variability)
ENGINE_PROPERTIES = {
    "reflectionProbe:shape": ("token", "box", Sdf.VariabilityUniform),
    "reflectionProbe:radius": ("float", 5.0, Sdf.VariabilityVarying),
    "reflectionProbe:blendDistancePositive": ("float3", None, Sdf.VariabilityVarying),
    "reflectionProbe:blendDistanceNegative": ("float3", None, Sdf.VariabilityVarying),
    "reflectionProbe:weight": ("float", 1.0, Sdf.VariabilityVarying),
    "reflectionProbe:falloff": ("float", None, Sdf.VariabilityVarying),
}

# SPEC §2, ReflectionProbeBindingAPI: attribute -> (type name, variability)
BINDING_ATTRIBUTES = {
    "primvars:reflectionProbe:weights": ("float[]", Sdf.VariabilityVarying),
    "primvars:reflectionProbe:skyWeight": ("float[]", Sdf.VariabilityVarying),
    "reflectionProbe:rule": ("token", Sdf.VariabilityUniform),
    "primvars:reflectionProbe:weightsTexture": ("asset", Sdf.VariabilityVarying),
}
BINDING_RELATIONSHIPS = {"reflectionProbe:probes"}

SCENE_USDA = """\
#usda 1.0
(
    defaultPrim = "World"
)

def Xform "World"
{
    def Xform "AuthoredProbe" (
        prepend apiSchemas = ["ReflectionProbeAPI"]
    )
    {
    }

    def Xform "PlainXform"
    {
    }

    def Scope "Group"
    {
    }

    def Mesh "Floor"
    {
        point3f[] points = [(-1, 0, -1), (1, 0, -1), (1, 0, 1), (-1, 0, 1)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
    }
}
"""


def _child_env(**extra: str) -> dict[str, str]:
    """The environment of a child interpreter, without inherited USD plugin paths."""
    env = {k: v for k, v in os.environ.items() if k not in ("PXR_PLUGINPATH_NAME", "PYTHONPATH")}
    env.update(extra)
    return env


def _run_child(code: str, cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        check=False,
        cwd=cwd,
        env=_child_env(**env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, f"child failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def _schema_gen(*args: str) -> subprocess.CompletedProcess[str]:
    """``python -m usdprobe.schema_gen ARGS`` from the checkout; the caller checks the code."""
    return subprocess.run(
        [sys.executable, "-m", "usdprobe.schema_gen", *args],
        check=False,
        cwd=REPO_ROOT,
        env=_child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )


def _last_json_line(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])


@pytest.fixture
def stage(tmp_path: Path) -> Usd.Stage:
    path = tmp_path / "scene.usda"
    path.write_text(SCENE_USDA, encoding="utf-8")
    opened = Usd.Stage.Open(str(path))
    assert opened, f"could not open {path}"
    return opened


# --- registration in this process -------------------------------------------------------


def test_import_registered_the_schemas() -> None:
    plugin.ensure_registered()  # must not raise
    registry = Usd.SchemaRegistry()
    assert registry.FindAppliedAPIPrimDefinition("ReflectionProbeAPI") is not None
    assert registry.FindAppliedAPIPrimDefinition("ReflectionProbeBindingAPI") is not None


def test_tftype_names_and_schema_kind() -> None:
    for identifier, tftype in (
        ("ReflectionProbeAPI", "UsdProbeReflectionProbeAPI"),
        ("ReflectionProbeBindingAPI", "UsdProbeReflectionProbeBindingAPI"),
    ):
        t = Usd.SchemaRegistry.GetTypeFromSchemaTypeName(identifier)
        assert t.typeName == tftype
        assert Tf.Type.FindByName(tftype) == t
        assert Usd.SchemaRegistry.GetSchemaKind(t) == Usd.SchemaKind.SingleApplyAPI
        assert Usd.SchemaRegistry.IsAppliedAPISchema(t)
        assert not Usd.SchemaRegistry.IsMultipleApplyAPISchema(t)
        assert Usd.SchemaRegistry.GetSchemaTypeName(t) == identifier


def test_plugin_is_registered_from_plugin_path() -> None:
    path = Path(usdprobe.plugin_path())
    assert (path / "plugInfo.json").is_file()
    assert path == Path(plugin.plugin_path())
    found = Plug.Registry().GetPluginWithName("usdprobe")
    assert found is not None
    assert Path(found.resourcePath).resolve() == (path.parent / "schema").resolve()
    assert (Path(found.resourcePath) / "generatedSchema.usda").is_file()
    # Registering again is a no-op and keeps the schemas.
    assert Plug.Registry().RegisterPlugins(str(path)) == []
    plugin.register()
    plugin.ensure_registered()


def test_committed_pluginfo_is_strict_json_with_the_fixed_fields() -> None:
    data = json.loads((CHECKOUT_PLUGINFO / "plugInfo.json").read_text(encoding="utf-8"))
    (entry,) = data["Plugins"]
    assert entry["Name"] == "usdprobe"
    assert entry["Type"] == "python"
    assert entry["Root"] == ".."
    assert entry["ResourcePath"] == "schema"
    assert entry["LibraryPath"] == ""
    types = entry["Info"]["Types"]
    assert types["UsdProbeReflectionProbeAPI"]["schemaIdentifier"] == "ReflectionProbeAPI"
    assert types["UsdProbeReflectionProbeAPI"]["apiSchemaCanOnlyApplyTo"] == ["Xformable"]
    assert types["UsdProbeReflectionProbeBindingAPI"]["schemaKind"] == "singleApplyAPI"
    assert (REPO_ROOT / "schema" / "generatedSchema.usda").is_file()


# --- ReflectionProbeAPI -----------------------------------------------------------------


def test_probe_api_fallbacks_on_authored_and_applied_prims(stage: Usd.Stage) -> None:
    authored = stage.GetPrimAtPath("/World/AuthoredProbe")
    applied = stage.GetPrimAtPath("/World/PlainXform")
    assert authored.HasAPI("ReflectionProbeAPI")
    assert not applied.HasAPI("ReflectionProbeAPI")
    assert applied.ApplyAPI("ReflectionProbeAPI")
    assert applied.HasAPI("ReflectionProbeAPI")
    assert "ReflectionProbeAPI" in applied.GetAppliedSchemas()

    for prim in (authored, applied):
        for name, (type_name, fallback) in PROBE_PROPERTIES.items():
            attr = prim.GetAttribute(name)
            assert attr.IsDefined(), f"{prim.GetPath()} lacks {name}"
            assert str(attr.GetTypeName()) == type_name, name
            assert attr.GetVariability() == Sdf.VariabilityVarying, name
            assert not attr.HasAuthoredValue(), name
            value = attr.Get()
            if fallback is None:
                assert value is None, f"{name} should have no fallback, got {value!r}"
                assert not attr.HasFallbackValue(), name
            else:
                assert attr.HasFallbackValue(), name
                assert value == fallback, f"{name}: {value!r} != {fallback!r}"
                assert type(value) is type(fallback), name


def test_probe_api_has_exactly_the_spec_properties() -> None:
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("ReflectionProbeAPI")
    assert set(definition.GetPropertyNames()) == set(PROBE_PROPERTIES) | set(ENGINE_PROPERTIES)
    for name in PROBE_PROPERTIES:
        assert definition.GetSchemaAttributeSpec(name) is not None, name


def test_engine_properties_have_the_spec_types_and_fallbacks(stage: Usd.Stage) -> None:
    prim = stage.GetPrimAtPath("/World/PlainXform")
    assert prim.ApplyAPI("ReflectionProbeAPI")
    for name, (type_name, fallback, variability) in ENGINE_PROPERTIES.items():
        attr = prim.GetAttribute(name)
        assert str(attr.GetTypeName()) == type_name, name
        assert attr.GetVariability() == variability, name
        assert attr.Get() == fallback, name
    shape = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("ReflectionProbeAPI") \
        .GetSchemaAttributeSpec("reflectionProbe:shape")
    assert list(shape.allowedTokens) == ["box", "sphere"]


def test_probe_api_documentation_survives_as_brief() -> None:
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("ReflectionProbeAPI")
    assert "reflection probe" in definition.GetDocumentation()
    for name in PROBE_PROPERTIES:
        assert definition.GetPropertyDocumentation(name), f"{name} has no doc"
    assert "world units" in definition.GetPropertyDocumentation("reflectionProbe:blendDistance")
    assert "local space" in definition.GetPropertyDocumentation("reflectionProbe:boxSize")
    assert "local space" in definition.GetPropertyDocumentation("reflectionProbe:boxOffset")


def test_probe_api_can_only_apply_to_xformable(stage: Usd.Stage) -> None:
    assert Usd.SchemaRegistry.GetAPISchemaCanOnlyApplyToTypeNames("ReflectionProbeAPI") == [
        "Xformable"
    ]
    scope = stage.GetPrimAtPath("/World/Group")
    assert scope.IsA(UsdGeom.Scope)
    can, why_not = scope.CanApplyAPI("ReflectionProbeAPI")
    assert can is False
    assert "Xformable" in why_not
    for path in ("/World/PlainXform", "/World/Floor"):  # an Xform and a Mesh are Xformable
        can, why_not = stage.GetPrimAtPath(path).CanApplyAPI("ReflectionProbeAPI")
        assert can is True, why_not


def test_authored_values_override_fallbacks(stage: Usd.Stage) -> None:
    prim = stage.GetPrimAtPath("/World/AuthoredProbe")
    prim.GetAttribute("reflectionProbe:importance").Set(3)
    prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(2, 4, 6))
    prim.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath("env.exr"))
    assert prim.GetAttribute("reflectionProbe:importance").Get() == 3
    assert prim.GetAttribute("reflectionProbe:boxSize").Get() == Gf.Vec3f(2, 4, 6)
    assert prim.GetAttribute("reflectionProbe:cubemap").Get().path == "env.exr"
    layer_text = stage.GetRootLayer().ExportToString()
    assert "int reflectionProbe:importance = 3" in layer_text
    assert "float3 reflectionProbe:boxSize = (2, 4, 6)" in layer_text


# --- ReflectionProbeBindingAPI ----------------------------------------------------------


def test_binding_api_properties(stage: Usd.Stage) -> None:
    mesh = stage.GetPrimAtPath("/World/Floor")
    assert mesh.ApplyAPI("ReflectionProbeBindingAPI")
    assert mesh.HasAPI("ReflectionProbeBindingAPI")

    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("ReflectionProbeBindingAPI")
    assert set(definition.GetPropertyNames()) == set(BINDING_ATTRIBUTES) | BINDING_RELATIONSHIPS

    for name, (type_name, variability) in BINDING_ATTRIBUTES.items():
        attr = mesh.GetAttribute(name)
        assert attr.IsDefined(), name
        assert str(attr.GetTypeName()) == type_name, name
        assert attr.GetVariability() == variability, name
        assert attr.Get() is None, f"{name} should have no fallback"
        assert definition.GetPropertyDocumentation(name), f"{name} has no doc"

    for name in BINDING_RELATIONSHIPS:
        rel = mesh.GetRelationship(name)
        assert rel.IsDefined(), name
        assert rel.GetTargets() == []
        assert not mesh.GetAttribute(name).IsDefined()

    rule = mesh.GetAttribute("reflectionProbe:rule")
    assert list(rule.GetMetadata("allowedTokens")) == ["urp", "urp-forward-plus", "hdrp", "godot",
                                                      "eevee", "bevy"]

    primvars = UsdGeom.PrimvarsAPI(mesh)
    for short in (
        "reflectionProbe:weights",
        "reflectionProbe:skyWeight",
        "reflectionProbe:weightsTexture",
    ):
        assert primvars.HasPrimvar(short), short
        assert UsdGeom.Primvar.IsPrimvar(mesh.GetAttribute("primvars:" + short))
    doc = definition.GetPropertyDocumentation("primvars:reflectionProbe:weights")
    assert "elementSize" in doc


def test_binding_api_round_trip_as_a_bake_writes_it(stage: Usd.Stage, tmp_path: Path) -> None:
    probe = stage.GetPrimAtPath("/World/AuthoredProbe")
    mesh = stage.GetPrimAtPath("/World/Floor")
    mesh.ApplyAPI("ReflectionProbeBindingAPI")
    mesh.GetRelationship("reflectionProbe:probes").SetTargets([probe.GetPath()])
    mesh.GetAttribute("reflectionProbe:rule").Set("urp")
    primvars = UsdGeom.PrimvarsAPI(mesh)
    weights = primvars.GetPrimvar("reflectionProbe:weights")
    weights.SetInterpolation(UsdGeom.Tokens.vertex)
    weights.SetElementSize(1)
    weights.Set([1.0, 0.5, 0.25, 0.0])
    sky = primvars.GetPrimvar("reflectionProbe:skyWeight")
    sky.SetInterpolation(UsdGeom.Tokens.vertex)
    sky.Set([0.0, 0.5, 0.75, 1.0])

    out = tmp_path / "baked.usda"
    stage.GetRootLayer().Export(str(out))
    reopened = Usd.Stage.Open(str(out))
    mesh = reopened.GetPrimAtPath("/World/Floor")
    assert mesh.HasAPI("ReflectionProbeBindingAPI")
    assert mesh.GetRelationship("reflectionProbe:probes").GetTargets() == [probe.GetPath()]
    assert mesh.GetAttribute("reflectionProbe:rule").Get() == "urp"
    weights = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("reflectionProbe:weights")
    assert weights.GetInterpolation() == UsdGeom.Tokens.vertex
    assert weights.GetElementSize() == 1
    assert list(weights.Get()) == [1.0, 0.5, 0.25, 0.0]


# --- generated files --------------------------------------------------------------------


def test_generated_files_do_not_drift() -> None:
    if importlib.util.find_spec("jinja2") is None:
        pytest.skip("jinja2 is not installed: usdGenSchema (the drift check) needs it")
    proc = _schema_gen("--check")
    assert proc.returncode == 0, (
        "schema/generatedSchema.usda or plugInfo/plugInfo.json is stale; run "
        f"`python -m usdprobe.schema_gen`:\n{proc.stdout}\n{proc.stderr}"
    )


def test_check_reports_drift_and_regeneration_fixes_it(tmp_path: Path) -> None:
    if importlib.util.find_spec("jinja2") is None:
        pytest.skip("jinja2 is not installed: usdGenSchema (the drift check) needs it")
    root = tmp_path / "copy"
    shutil.copytree(REPO_ROOT / "schema", root / "schema")
    shutil.copytree(REPO_ROOT / "plugInfo", root / "plugInfo")
    source = root / "schema" / "schema.usda"
    source.write_text(
        source.read_text(encoding="utf-8").replace(
            "int reflectionProbe:importance = 1", "int reflectionProbe:importance = 7"
        ),
        encoding="utf-8",
    )
    stale = _schema_gen("--root", str(root), "--check")
    assert stale.returncode == 1, stale.stdout + stale.stderr
    assert "schema/generatedSchema.usda: stale" in stale.stdout
    assert "reflectionProbe:importance = 7" in stale.stdout
    assert "plugInfo/plugInfo.json" not in stale.stdout  # only the schema layer changed

    fixed = _schema_gen("--root", str(root))
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    assert "int reflectionProbe:importance = 7" in (
        root / "schema" / "generatedSchema.usda"
    ).read_text(encoding="utf-8")
    again = _schema_gen("--root", str(root), "--check")
    assert again.returncode == 0, again.stdout + again.stderr


def test_build_pluginfo_post_processing() -> None:
    generated = textwrap.dedent(
        """\
        # Portions of this file auto-generated by usdGenSchema.
        # Edits will survive regeneration except for comments and
        # changes to types with autoGenerated=true.
        {
            "Plugins": [
                {
                    "Info": {"Types": {"UsdProbeFooAPI": {"autoGenerated": true,
                        "schemaIdentifier": "FooAPI", "bases": ["UsdAPISchemaBase"],
                        "schemaKind": "singleApplyAPI"}}},
                    "LibraryPath": "@PLUG_INFO_LIBRARY_PATH@",
                    "Name": "usdProbe",
                    "ResourcePath": "@PLUG_INFO_RESOURCE_PATH@",
                    "Root": "@PLUG_INFO_ROOT@",
                    "Type": "resource"
                }
            ]
        }
        """
    )
    text = schema_gen.build_pluginfo(generated)
    assert "@PLUG_INFO" not in text and not text.startswith("#")
    data = json.loads(text)
    (entry,) = data["Plugins"]
    assert {k: entry[k] for k in schema_gen.PLUGIN_FIELDS} == schema_gen.PLUGIN_FIELDS
    assert list(entry["Info"]["Types"]) == ["UsdProbeFooAPI"]
    assert text == schema_gen.dump_json(data)  # sorted keys, indent 4: stable
    assert schema_gen.build_pluginfo(generated) == text

    # Hand-added plugin metadata survives regeneration; stale generated types do not.
    existing = json.loads(text)
    info = existing["Plugins"][0]["Info"]
    info["Validators"] = {"keywords": ["usdprobe"]}
    info["Types"]["UsdProbeUsdviewPlugin"] = {"bases": ["pxr.Usdviewq.plugin.PluginContainer"]}
    info["Types"]["UsdProbeOldAPI"] = {"autoGenerated": True, "schemaIdentifier": "OldAPI"}
    merged = json.loads(schema_gen.build_pluginfo(generated, json.dumps(existing)))
    merged_info = merged["Plugins"][0]["Info"]
    assert merged_info["Validators"] == {"keywords": ["usdprobe"]}
    assert set(merged_info["Types"]) == {"UsdProbeFooAPI", "UsdProbeUsdviewPlugin"}


# --- registration timing, in child interpreters -----------------------------------------


def test_pxr_pluginpath_name_alone_registers_the_schemas(tmp_path: Path) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text(SCENE_USDA, encoding="utf-8")
    proc = _run_child(
        f"""
        import json, sys
        from pxr import Plug, Usd
        stage = Usd.Stage.Open({str(scene)!r})
        probe = stage.GetPrimAtPath("/World/PlainXform")
        probe.ApplyAPI("ReflectionProbeAPI")
        values = {{n: probe.GetAttribute(n).Get() for n in {sorted(PROBE_PROPERTIES)!r}}}
        authored = stage.GetPrimAtPath("/World/AuthoredProbe")
        print(json.dumps({{
            "usdprobe_imported": any(m.split(".")[0] == "usdprobe" for m in sys.modules),
            "has_api": probe.HasAPI("ReflectionProbeAPI"),
            "authored_has_api": authored.HasAPI("ReflectionProbeAPI"),
            "resource": Plug.Registry().GetPluginWithName("usdprobe").resourcePath,
            "values": {{n: (list(v) if hasattr(v, "__len__") else v) for n, v in values.items()}},
        }}))
        """,
        cwd=tmp_path,
        PXR_PLUGINPATH_NAME=str(CHECKOUT_PLUGINFO),
    )
    result = _last_json_line(proc.stdout)
    assert result["usdprobe_imported"] is False
    assert result["has_api"] and result["authored_has_api"]
    assert Path(result["resource"]).resolve() == (REPO_ROOT / "schema").resolve()
    expected = {
        n: (list(v) if isinstance(v, Gf.Vec3f) else v) for n, (_, v) in PROBE_PROPERTIES.items()
    }
    assert result["values"] == expected


def test_import_after_the_registry_is_built_warns_once_and_bake_guard_raises(
    tmp_path: Path,
) -> None:
    proc = _run_child(
        """
        import json, warnings
        from pxr import Tf, Usd
        Usd.SchemaRegistry()
        stage = Usd.Stage.CreateInMemory()
        stage.DefinePrim("/Typed", "Xform")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            import usdprobe
            from usdprobe import plugin
            plugin.register()  # idempotent: no second warning
            plugin.register()
        try:
            plugin.ensure_registered()
            raised = None
        except Exception as exc:
            raised = {"type": type(exc).__name__, "module": type(exc).__module__,
                      "message": str(exc), "is_usdprobe_error": isinstance(
                          exc, __import__("usdprobe.errors").errors.UsdProbeError)}
        try:
            stage.GetPrimAtPath("/Typed").ApplyAPI("ReflectionProbeAPI")
            apply_error = None
        except Tf.ErrorException as exc:
            apply_error = str(exc)
        print(json.dumps({
            "warnings": [{"category": w.category.__name__, "message": str(w.message)}
                         for w in caught],
            "raised": raised,
            "apply_error": apply_error,
            "plugin_path": usdprobe.plugin_path(),
        }))
        """,
        cwd=tmp_path,
        PYTHONPATH=str(REPO_ROOT),
    )
    result = _last_json_line(proc.stdout)
    ours = [w for w in result["warnings"] if w["category"] == "UsdProbeRegistrationWarning"]
    assert len(ours) == 1, result["warnings"]
    message = ours[0]["message"]
    assert "schema registry was built before usdprobe" in message
    assert "import usdprobe before any USD stage with typed prims is opened" in message
    assert f"PXR_PLUGINPATH_NAME={result['plugin_path']} before the process starts" in message

    assert result["raised"] is not None, "ensure_registered() did not raise"
    assert result["raised"]["type"] == RegistrationError.__name__
    assert result["raised"]["module"] == "usdprobe.errors"
    assert result["raised"]["is_usdprobe_error"] is True
    assert result["raised"]["message"] == message
    assert result["apply_error"] and "Cannot find a valid schema" in result["apply_error"]


def test_fresh_import_is_silent(tmp_path: Path) -> None:
    proc = _run_child(
        """
        import warnings
        warnings.simplefilter("error")
        import usdprobe
        usdprobe.plugin.ensure_registered()
        from pxr import Usd
        stage = Usd.Stage.CreateInMemory()
        assert stage.DefinePrim("/P", "Xform").ApplyAPI("ReflectionProbeAPI")
        print("ok")
        """,
        cwd=tmp_path,
        PYTHONPATH=str(REPO_ROOT),
    )
    assert proc.stdout.strip().splitlines()[-1] == "ok"
    assert "UsdProbeRegistrationWarning" not in proc.stderr


def _copy_plugin(dest: Path, *, with_schema: bool) -> Path:
    shutil.copytree(CHECKOUT_PLUGINFO, dest / "plugInfo")
    (dest / "schema").mkdir()
    if with_schema:
        shutil.copy2(REPO_ROOT / "schema" / "generatedSchema.usda", dest / "schema")
    return dest / "plugInfo"


STALE_COPY_CHILD = """
import json, warnings
from pxr import Plug
Plug.Registry().GetAllPlugins()  # Plug reads PXR_PLUGINPATH_NAME now: that copy wins
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import usdprobe
try:
    usdprobe.plugin.ensure_registered()
    raised = None
except usdprobe.errors.RegistrationError as exc:
    raised = str(exc)
print(json.dumps({
    "resource": Plug.Registry().GetPluginWithName("usdprobe").resourcePath,
    "warnings": [str(w.message) for w in caught
                 if w.category.__name__ == "UsdProbeRegistrationWarning"],
    "raised": raised,
}))
"""


def test_another_good_copy_of_the_plugin_is_accepted(tmp_path: Path) -> None:
    other = _copy_plugin(tmp_path / "other", with_schema=True)
    proc = _run_child(
        STALE_COPY_CHILD, cwd=tmp_path, PYTHONPATH=str(REPO_ROOT), PXR_PLUGINPATH_NAME=str(other)
    )
    result = _last_json_line(proc.stdout)
    assert Path(result["resource"]).resolve() == (tmp_path / "other" / "schema").resolve()
    assert result["warnings"] == []
    assert result["raised"] is None


def test_a_broken_copy_of_the_plugin_is_named(tmp_path: Path) -> None:
    other = _copy_plugin(tmp_path / "other", with_schema=False)
    proc = _run_child(
        STALE_COPY_CHILD, cwd=tmp_path, PYTHONPATH=str(REPO_ROOT), PXR_PLUGINPATH_NAME=str(other)
    )
    result = _last_json_line(proc.stdout)
    assert len(result["warnings"]) == 1
    message = result["warnings"][0]
    assert "another plugin named 'usdprobe'" in message
    assert str(tmp_path / "other" / "schema") in message
    assert result["raised"] == message


def test_registration_error_is_a_usdprobe_error() -> None:
    assert issubclass(RegistrationError, UsdProbeError)
    assert issubclass(plugin.UsdProbeRegistrationWarning, UserWarning)
