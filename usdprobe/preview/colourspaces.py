"""RGB colour spaces by their USD / OIIO names, and conversions between them (colour-science).

USD names colour spaces with the colour interop IDs (``lin_rec709_scene``, ``lin_ap1_scene``,
``srgb_rec709_scene``, …; ``Gf.ColorSpaceNames``); cubemap.py speaks the SPEC §6 short forms
(``lin_rec709``, ``srgb_rec709``). Both map to one colour-science RGB colour space plus
whether the values are encoded (an sRGB / gamma transfer) or linear.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import UsageError

with warnings.catch_warnings():
    # colour-science warns on import that SciPy / Matplotlib are missing; neither is needed.
    warnings.simplefilter("ignore")
    import colour

DEFAULT_RENDERING_SPACE = "lin_rec709_scene"  # USD's default rendering space (UsdColorSpaceAPI)

# interop ID (without "_scene") → (colour-science RGB colour space, values are encoded)
_SPACES = {
    "lin_rec709": ("ITU-R BT.709", False),
    "srgb_rec709": ("sRGB", True),
    "g22_rec709": ("Gamma 2.2 Encoded Rec.709", True),
    "g18_rec709": ("Gamma 1.8 Encoded Rec.709", True),
    "lin_ap1": ("ACEScg", False),
    "srgb_ap1": ("sRGB Encoded AP1", True),
    "g22_ap1": ("Gamma 2.2 Encoded AP1", True),
    "lin_ap0": ("ACES2065-1", False),
    "lin_rec2020": ("ITU-R BT.2020", False),
    "lin_p3d65": ("P3-D65", False),
    "lin_displayp3": ("P3-D65", False),
    "srgb_p3d65": ("sRGB Encoded P3-D65", True),
    "srgb_displayp3": ("Display P3", True),
    "lin_adobergb": ("Adobe RGB (1998)", False),
    "g22_adobergb": ("Gamma 2.2 Encoded AdobeRGB", True),
    "lin_ciexyzd65": ("CIE XYZ-D65 - Scene-referred", False),
}
_ALIASES = {"linear": "lin_rec709", "lin_srgb": "lin_rec709", "scene_linear": "lin_rec709",
            "srgb": "srgb_rec709", "srgb_texture": "srgb_rec709", "acescg": "lin_ap1"}
KNOWN_SPACES = tuple(f"{name}_scene" for name in _SPACES)


def _key(name: str) -> str:
    key = name.strip().lower().removesuffix("_scene").removesuffix("_display")
    return _ALIASES.get(key, key)


def is_known_space(name: str) -> bool:
    return _key(name) in _SPACES


def rgb_colourspace(name: str) -> tuple[colour.RGB_Colourspace, bool]:
    """(colour-science colour space, encoded?) for a USD / OIIO colour space name."""
    try:
        cs_name, encoded = _SPACES[_key(name)]
    except KeyError:
        raise UsageError(f"colour space {name!r} is not supported; "
                         f"supported: {', '.join(KNOWN_SPACES)}") from None
    return colour.RGB_COLOURSPACES[cs_name], encoded


def convert_rgb(rgb: np.ndarray, source: str, target: str) -> np.ndarray:
    """RGB values (…, 3) from colour space ``source`` to ``target`` (names as USD/OIIO give them).

    Decodes the source transfer function and encodes the target's, so both linear and
    encoded spaces work; white points are adapted with CAT02 (colour-science's default).
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    if _key(source) == _key(target):
        return rgb.copy()
    src, src_encoded = rgb_colourspace(source)
    dst, dst_encoded = rgb_colourspace(target)
    linear = np.asarray(src.cctf_decoding(rgb), dtype=np.float64) if src_encoded else rgb
    # colour-science's sRGB and BT.709 carry slightly different derived matrices; spaces with
    # the same primaries and white differ only in their transfer, so skip the matrix then.
    if not _same_primaries(src, dst):
        linear = np.asarray(colour.RGB_to_RGB(linear, src, dst), dtype=np.float64)
    return np.asarray(dst.cctf_encoding(linear), dtype=np.float64) if dst_encoded else linear


def decode_to_linear(rgb: np.ndarray, name: str) -> tuple[np.ndarray, str]:
    """Values of an encoded space decoded to the linear space with the same primaries.

    Returns (linear values, the linear space's name); linear input passes through. Irradiance
    has to be integrated on linear values, and the primaries converted afterwards.
    """
    cs, encoded = rgb_colourspace(name)
    if not encoded:
        return np.asarray(rgb, dtype=np.float64), name
    linear = np.asarray(cs.cctf_decoding(np.asarray(rgb, dtype=np.float64)), dtype=np.float64)
    same = next(f"{k}_scene" for k, (n, enc) in _SPACES.items()
                if not enc and _same_primaries(colour.RGB_COLOURSPACES[n], cs))
    return linear, same


def _same_primaries(a: colour.RGB_Colourspace, b: colour.RGB_Colourspace) -> bool:
    return (np.allclose(a.primaries, b.primaries, atol=1e-4)
            and np.allclose(a.whitepoint, b.whitepoint, atol=1e-4))


def XYZ_to_space(xyz: np.ndarray, target: str) -> np.ndarray:  # colour-science's naming
    """CIE XYZ (D65, Y = 1 white) to RGB in ``target`` (encoded if the space is)."""
    cs, encoded = rgb_colourspace(target)
    d65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    return np.asarray(colour.XYZ_to_RGB(np.asarray(xyz, dtype=np.float64), cs, illuminant=d65,
                                        apply_cctf_encoding=encoded), dtype=np.float64)


def linear_to_srgb8(rgb: np.ndarray, source: str = DEFAULT_RENDERING_SPACE) -> np.ndarray:
    """Values in ``source`` to 8-bit sRGB for a picture (clipped to the sRGB gamut)."""
    linear = np.clip(convert_rgb(rgb, source, "lin_rec709_scene"), 0.0, 1.0)
    srgb = np.asarray(colour.cctf_encoding(linear, function="sRGB"))
    return np.round(np.clip(srgb, 0.0, 1.0) * 255).astype(np.uint8)
