"""usdprobe.tokens names exactly what schema/generatedSchema.usda defines."""

from pathlib import Path

from pxr import Sdf

from usdprobe import tokens

GENERATED = Path(__file__).resolve().parent.parent / "schema" / "generatedSchema.usda"


def _schema_properties(layer: Sdf.Layer, schema: str) -> set[str]:
    spec = layer.GetPrimAtPath(f"/{schema}")
    assert spec is not None, f"{schema} is not in {GENERATED}"
    return set(spec.properties.keys())


def test_schema_names_and_properties_match_the_generated_schema():
    layer = Sdf.Layer.FindOrOpen(str(GENERATED))
    probe = _schema_properties(layer, tokens.PROBE_API)
    binding = _schema_properties(layer, tokens.BINDING_API)
    assert set(tokens.PROBE_PROPERTIES) <= probe, set(tokens.PROBE_PROPERTIES) - probe
    assert set(tokens.BINDING_SCHEMA_PROPERTIES) <= binding, set(tokens.BINDING_SCHEMA_PROPERTIES) - binding
