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

# ReflectionProbeBindingAPI (SPEC §2), what a bake writes
PROBES_REL = "reflectionProbe:probes"
RULE = "reflectionProbe:rule"
WEIGHTS = "primvars:reflectionProbe:weights"
SKY_WEIGHT = "primvars:reflectionProbe:skyWeight"
WEIGHTS_TEXTURE = "primvars:reflectionProbe:weightsTexture"

PROBE_PROPERTIES = (IMPORTANCE, BLEND_DISTANCE, BOX_SIZE, BOX_OFFSET, BOX_PROJECTION, INTENSITY,
                    CUBEMAP, *ENGINE_PROPERTIES)
BINDING_SCHEMA_PROPERTIES = (PROBES_REL, RULE, WEIGHTS, SKY_WEIGHT, WEIGHTS_TEXTURE)
