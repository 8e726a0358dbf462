"""The SPEC §9 engine rules (HDRP, Godot, EEVEE Next, Bevy): one module per engine, shared mapping."""
