"""The pure numpy middle: probe volumes, weights, rules, selection, area, rasterisation (no pxr)."""
