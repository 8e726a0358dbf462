"""The preview palette: one colour per probe, equally spaced hues in Oklab, plus a sky grey.

Colours are picked in OkLCh (Oklab in polar form; Björn Ottosson 2020), a perceptually
uniform space: at one lightness and one chroma, equally spaced hues look equally bright and
equally far apart, which a hue wheel in RGB does not. They are converted (colour-science)
to the stage's rendering space, linear Rec.709 unless the stage says otherwise. Lightness
0.75 and chroma 0.12 keep every hue inside the Rec.709 gamut (and so inside every wider one).
"""

from __future__ import annotations

import numpy as np

from .colourspaces import DEFAULT_RENDERING_SPACE, XYZ_to_space, colour, rgb_colourspace

LIGHTNESS = 0.75  # OkLCh L of every probe colour
CHROMA = 0.12  # OkLCh C: the largest chroma with all hues inside Rec.709 at L 0.75
FIRST_HUE = 25.0  # degrees: probe 0 is a warm red
SKY_LIGHTNESS = 0.6  # Oklab L of the sky's neutral grey: darker than every probe colour


def probe_palette(count: int, colour_space: str = DEFAULT_RENDERING_SPACE) -> np.ndarray:
    """``count`` colours (count, 3) in ``colour_space``: hues FIRST_HUE + i·360°/count.

    Policy: count 0 gives an empty (0, 3) array.
    """
    if count <= 0:
        return np.zeros((0, 3))
    hues = FIRST_HUE + np.arange(count) * 360.0 / count
    lch = np.column_stack([np.full(count, LIGHTNESS), np.full(count, CHROMA), hues % 360.0])
    xyz = colour.Oklab_to_XYZ(colour.Oklch_to_Oklab(lch))
    return np.clip(XYZ_to_space(xyz, colour_space), 0.0, None).reshape(count, 3)


def sky_grey(colour_space: str = DEFAULT_RENDERING_SPACE) -> np.ndarray:
    """The sky's neutral grey (3,): Oklab (SKY_LIGHTNESS, 0, 0) as equal RGB in the space.

    Neutral means R = G = B in the target space, whatever its white point; the level is the
    luminance of that Oklab grey (about 0.216), encoded when the space is encoded.
    """
    level = float(colour.Oklab_to_XYZ(np.array([SKY_LIGHTNESS, 0.0, 0.0]))[1])
    cs, encoded = rgb_colourspace(colour_space)
    return np.full(3, float(cs.cctf_encoding(level)) if encoded else level)
