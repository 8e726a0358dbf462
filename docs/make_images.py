"""Make the pictures of the docs (``docs/images/``) from the samples: run ``python
docs/make_images.py`` from the checkout after a change that moves what they show.

* ``room_preview_RULE.png``, one per rule: ``usdprobe preview samples/room.usda -o
  PREVIEW.usda --rule RULE --png FILE`` (the picture of `usdprobe.preview.picture`: top and
  front views, the rule's volumes outlined, a legend). ``tests/test_docs.py`` renders them
  again and fails when the committed ones no longer match.
* ``view_room.png``: ``usdprobe view`` of ``samples/room.usda``'s bake, opened in headless
  Chromium (Debian's ``chromium``, software WebGL; driven as ``tests/browser.py`` drives it
  for the browser tests) at 1000 × 640 CSS pixels, after a click on the table top, so that
  the panel shows that point's weights and why; stored with 6 bits per channel (a posterised
  PNG, 40 % smaller than the browser's, within 2 levels of it). Skipped, with a line saying
  so, where chromium is missing.

Every picture must stay under 150 kB (the test checks it).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
IMAGES = ROOT / "docs" / "images"
ROOM = ROOT / "samples" / "room.usda"
RULES = ("urp", "urp-forward-plus", "hdrp", "godot", "eevee", "bevy")
MAX_BYTES = 150_000
VIEW_SIZE = (1000, 640)
TABLE_TOP = (0.45, 0.78, 0.5)  # a point on the table's top face (samples/README.md)


def preview_picture(rule: str, out: Path) -> Path:
    """The preview picture of the sample room under ``rule``, written to ``out``."""
    from usdprobe.cli import main

    with tempfile.TemporaryDirectory() as scratch:
        layer = Path(scratch) / "room.preview.usda"
        status = main(["preview", str(ROOM), "-o", str(layer), "--rule", rule, "--png", str(out)])
    if status != 0:
        raise SystemExit(f"usdprobe preview --rule {rule} failed ({status})")
    return out


def view_screenshot(out: Path) -> Path | None:
    """A screenshot of the sample room's view page after a click on the table top, or None
    without chromium."""
    sys.path.insert(0, str(ROOT / "tests"))
    from browser import Browser, find_chromium

    from usdprobe.cli import main

    chromium = find_chromium()
    if chromium is None:
        print("no chromium on PATH (Debian's chromium package): view_room.png not made")
        return None
    here = Path.cwd()
    with tempfile.TemporaryDirectory() as scratch:
        os.chdir(scratch)  # the page is titled with the input's name as given
        try:
            assert main(["bake", str(ROOM), "-o", "room.probes.usda", "--quiet"]) == 0
            assert main(["view", "room.probes.usda", "-o", "room.html"]) == 0
        finally:
            os.chdir(here)
        page_file = Path(scratch) / "room.html"
        with Browser(chromium, timeout=120) as browser:
            page = browser.page(*VIEW_SIZE)
            page.goto(page_file.as_uri(), "window.usdprobeView.ready || window.usdprobeView.error",
                      timeout=120)
            if page.evaluate("window.usdprobeView.error") is not None:
                raise SystemExit(f"the view page failed: {page.evaluate('window.usdprobeView.error')}")
            where = page.evaluate(f"window.usdprobeView.project({list(TABLE_TOP)})")
            page.click(where["x"], where["y"])
            browser.pump(0.5)
            pixels = page.screenshot()
    write_png(out, posterised(pixels))
    return out


def posterised(pixels: np.ndarray, bits: int = 6) -> np.ndarray:
    """``pixels`` (uint8) rounded to ``bits`` bits per channel: flat runs that PNG packs well."""
    step = 1 << (8 - bits)
    return np.minimum((pixels.astype(np.int32) + step // 2) // step * step, 255).astype(np.uint8)


def write_png(path: Path, pixels: np.ndarray) -> None:
    """(height, width, 3) uint8 as an 8-bit RGB PNG, compressed hard."""
    import OpenImageIO as oiio

    height, width, channels = pixels.shape
    spec = oiio.ImageSpec(width, height, channels, oiio.UINT8)
    spec.attribute("png:compressionLevel", 9)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec) or not out.write_image(np.ascontiguousarray(pixels)):
        raise SystemExit(f"cannot write {path}: {oiio.geterror()}")
    out.close()


def main() -> int:
    IMAGES.mkdir(exist_ok=True)
    made = [preview_picture(rule, IMAGES / f"room_preview_{rule}.png") for rule in RULES]
    made.append(view_screenshot(IMAGES / "view_room.png"))
    too_big = []
    for picture in filter(None, made):
        size = picture.stat().st_size
        print(f"{picture.relative_to(ROOT)}: {size:,} bytes")
        if size > MAX_BYTES:
            too_big.append(picture.name)
    if too_big:
        print(f"over {MAX_BYTES:,} bytes: {', '.join(too_big)}")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
