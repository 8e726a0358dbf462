"""The schema's names in one place: API schema names and every property a probe or a bake has.

A test checks each against ``schema/generatedSchema.usda``, so a rename in the schema source
fails here first instead of silently in five modules.
"""

PROBE_API = "ReflectionProbeAPI"
BINDING_API = "ReflectionProbeBindingAPI"

# ReflectionProbeAPI (SPEC §2)
IMPORTANCE = "reflectionProbe:importance"
BLEND_DISTANCE = "reflectionProbe:blendDistance"
BOX_SIZE = "reflectionProbe:boxSize"
BOX_OFFSET = "reflectionProbe:boxOffset"
BOX_PROJECTION = "reflectionProbe:boxProjection"
INTENSITY = "reflectionProbe:intensity"
CUBEMAP = "reflectionProbe:cubemap"
# ReflectionProbeAPI, SPEC §9 (engine rules)
SHAPE = "reflectionProbe:shape"
RADIUS = "reflectionProbe:radius"
BLEND_POSITIVE = "reflectionProbe:blendDistancePositive"
BLEND_NEGATIVE = "reflectionProbe:blendDistanceNegative"
WEIGHT = "reflectionProbe:weight"
FALLOFF = "reflectionProbe:falloff"
ENGINE_PROPERTIES = (SHAPE, RADIUS, BLEND_POSITIVE, BLEND_NEGATIVE, WEIGHT, FALLOFF)

# The schema's fallbacks (schema/schema.usda), used when a property has no value: the registry
# supplies them too, but only when usdprobe was registered in time. None: no fallback (the
# rule derives a value). A test keeps this table equal to the registry's.
FALLBACKS = {
    IMPORTANCE: 1,
    BLEND_DISTANCE: 1.0,
    BOX_SIZE: (10.0, 10.0, 10.0),
    BOX_OFFSET: (0.0, 0.0, 0.0),
    BOX_PROJECTION: False,
    INTENSITY: 1.0,
    SHAPE: "box",
    RADIUS: 5.0,
    BLEND_POSITIVE: None,
    BLEND_NEGATIVE: None,
    WEIGHT: 1.0,
    FALLOFF: None,
}

# ReflectionProbeBindingAPI (SPEC §2), what a bake writes
PROBES_REL = "reflectionProbe:probes"
RULE = "reflectionProbe:rule"
WEIGHTS = "primvars:reflectionProbe:weights"
SKY_WEIGHT = "primvars:reflectionProbe:skyWeight"
WEIGHTS_TEXTURE = "primvars:reflectionProbe:weightsTexture"

PROBE_PROPERTIES = (IMPORTANCE, BLEND_DISTANCE, BOX_SIZE, BOX_OFFSET, BOX_PROJECTION, INTENSITY,
                    CUBEMAP, *ENGINE_PROPERTIES)
BINDING_SCHEMA_PROPERTIES = (PROBES_REL, RULE, WEIGHTS, SKY_WEIGHT, WEIGHTS_TEXTURE)

# v2 names with an index (SPEC §2 slots layout, §5 texture files), not in the schema: a prim
# holds as many as it has slots or texture files.
WEIGHT_SLOT_PREFIX = "primvars:reflectionProbe:weight"  # + slot index: weight0, weight1, …
PRIMVAR_LAYOUTS = ("packed", "slots", "both")  # --primvars; packed = WEIGHTS with elementSize
TEXTURE_CHANNELS_ATTRIBUTE = "usdprobe:channels"  # EXR header: what each file's R, G, B, A hold
# SPEC §5 v3: the name of a zero channel that pads a file to RGB ("w0,sky,-"); readers skip it.
TEXTURE_PADDING = "-"
# UsdGeomPrimvar's indices attribute of primvar P is P + this; a bake never writes one, but
# blocks any it finds (a DCC exporter's indexed primvars would index the bake's arrays).
INDICES_SUFFIX = ":indices"


def weight_slot(slot: int) -> str:
    """The slots-layout primvar of slot ``slot``: ``primvars:reflectionProbe:weight{slot}``."""
    return f"{WEIGHT_SLOT_PREFIX}{slot}"


def weights_texture(index: int) -> str:
    """The asset primvar of texture file ``index``: ``weightsTexture``, then ``weightsTexture{i}``."""
    return WEIGHTS_TEXTURE if index == 0 else f"{WEIGHTS_TEXTURE}{index}"


def slot_index(name: str) -> int | None:
    """The slot of a slots-layout primvar name (``…:weight3`` → 3), else None."""
    slot = name.removeprefix(WEIGHT_SLOT_PREFIX)
    return int(slot) if slot != name and _is_index(slot) else None


def is_binding_property(name: str) -> bool:
    """Whether a bake owns the property ``name``: every layout's names, indexed ones included,
    and the ``:indices`` of each binding primvar."""
    if "reflectionProbe:" not in name:  # every one holds it: most names are a mesh's own
        return False
    primvar = name.removesuffix(INDICES_SUFFIX)
    if primvar != name:
        return primvar.startswith("primvars:") and is_binding_property(primvar)
    if name in BINDING_SCHEMA_PROPERTIES:
        return True
    if slot_index(name) is not None:
        return True
    texture = name.removeprefix(WEIGHTS_TEXTURE)
    return texture != name and _is_index(texture) and texture != "0"


def _is_index(text: str) -> bool:
    """Decimal digits without a leading zero (``0``, ``7``, ``12``; not ``07`` or ``²``)."""
    return text.isascii() and text.isdigit() and (text == "0" or text[0] != "0")
