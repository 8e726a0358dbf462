"""Compare what two usdprobe installs write, byte for byte: every rule, vertex and texture,
every layout, frames, instancing modes, usda and usdc, on the samples, the conformance scenes
and the public assets.

Run the old side from an install outside the checkout (``python -m usdprobe`` inside a
checkout runs the checkout's code)::

    python benchmarks/compare_outputs.py --old /path/to/old/venv/bin/usdprobe \\
        --new .venv/bin/usdprobe --work /tmp/compare

Each case bakes (or inspects, validates, previews) the same input into ``WORK/old`` and
``WORK/new`` (siblings, so relative paths match) and compares every file written. usdc
outputs that differ in bytes are compared as text too (``ExportToString``). ``--mask
fingerprints`` compares without the fingerprints (for another fingerprint format); ``--mask
fingerprint-keys`` compares after blanking the fingerprints' probe ``keys`` column (for a
change that re-defines what those keys hold); ``--mask spec-digests`` after blanking the
input layers' prim-spec digests (`usdprobe.source.layer_prints.spec_digests` hashed each
spec's fields in ``ListInfoKeys`` order, which varies from process to process). Exit 1 when any case differs.
"""

from __future__ import annotations

import argparse
import filecmp
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
# The shared folder beside the checkout (/work/main → /work/shared), or beside the folder of
# worktrees (/work/wt/NAME → /work/shared): without it the conformance scenes and assets,
# and their cases, would silently be left out.
SHARED = next((p for p in (ROOT.parent / "shared", ROOT.parent.parent / "shared") if p.exists()),
              ROOT.parent / "shared")
ASSETS = SHARED / "assets"
RULES = ("urp", "urp-forward-plus", "hdrp", "godot", "eevee", "bevy")


def cases() -> list[tuple[str, list[str], str]]:
    """(name, command arguments with {out} for the output, output suffix)."""
    out: list[tuple[str, list[str], str]] = []
    room, engines, props = (str(SAMPLES / n) for n in ("room.usda", "engines.usda", "props.usda"))
    for rule in RULES:
        for name, scene in (("room", room), ("engines", engines), ("props", props)):
            out.append((f"{name}-{rule}", ["bake", scene, "-o", "{out}", "--rule", rule], ".usda"))
        out.append((f"room-{rule}-slots", ["bake", room, "-o", "{out}", "--rule", rule,
                                           "--primvars", "slots"], ".usda"))
        out.append((f"room-{rule}-both-usdc", ["bake", room, "-o", "{out}", "--rule", rule,
                                               "--primvars", "both"], ".usdc"))
        out.append((f"room-{rule}-texture", ["bake", room, "-o", "{out}", "--rule", rule, "--mode",
                                             "texture", "--texture-size", "32"], ".usda"))
        out.append((f"room-{rule}-max1", ["bake", room, "-o", "{out}", "--rule", rule,
                                          "--max-probes", "1"], ".usda"))
        out.append((f"room-{rule}-uninstance", ["bake", room, "-o", "{out}", "--rule", rule,
                                                "--instancing", "uninstance"], ".usda"))
        out.append((f"room-{rule}-frames", ["bake", room, "-o", "{out}", "--rule", rule,
                                            "--frames", "1:4"], ".usda"))
        out.append((f"room-{rule}-inspect", ["inspect", room, "--prim", "/World/Props/Table/Geom",
                                             "--rule", rule, "--json"], ".json"))
        out.append((f"room-{rule}-preview", ["preview", room, "-o", "{out}", "--rule", rule], ".usda"))
    for rule in ("urp", "urp-forward-plus"):
        out.append((f"room-{rule}-honor", ["bake", room, "-o", "{out}", "--rule", rule,
                                           "--rotation", "honor"], ".usda"))
        out.append((f"room-{rule}-scale-ignore", ["bake", room, "-o", "{out}", "--rule", rule,
                                                  "--scale", "ignore"], ".usda"))
        for scene in sorted((SHARED / "conformance").glob("*.usda")):
            out.append((f"conformance-{scene.stem}-{rule}",
                        ["bake", str(scene), "-o", "{out}", "--rule", rule], ".usda"))
    out.append(("validate-room", ["validate", room, "--json"], ".json"))
    out.append(("validate-bad", ["validate", *map(str, sorted((SAMPLES / "bad").glob("*.usda"))),
                                 "--json"], ".json"))
    assets = [
        ("cesium", ASSETS / "usd-wg-assets/CesiumMan/CesiumMan.usdz", ["--frames", "1:48:8"]),
        ("pyramids", ASSETS / "usd-wg-assets/SubdivisionSurfaces/Creases_SpinningPyramids.usda",
         ["--frames", "1:192:24"]),
        ("lbs", ASSETS / "openusd/testUsdSkelBakeSkinning/lbs.usda", ["--frames", "1:30:5"]),
        ("velocity", ASSETS / "openusd/testUsdImagingGLVelocityMotion/scene.usda", ["--frames", "0:5"]),
        ("varying", ASSETS / "openusd/testUsdImagingGLVaryingTopology/varying.usda", ["--frames", "1:3"]),
        ("interpolation", ASSETS / "usd-wg-assets/PrimvarInterpolation/primvar_interpolation.usda", []),
        ("references", ASSETS / "usd-wg-assets/RelationshipEncapsulationTests/"
                                "ReferencedAssembliesWithInternalReferencesTest.usda", []),
        ("teapots", ASSETS / "usd-wg-assets/intent-vfx/scenes/teapotScene_layout.usd", []),
    ]
    for name, path, extra in assets:
        if path.exists():
            for rule in ("urp", "hdrp"):
                out.append((f"asset-{name}-{rule}", ["bake", str(path), "-o", "{out}", "--rule", rule,
                                                    *extra], ".usda"))
    return out


_KEYS = re.compile(r"double\[\] keys = \[[^\]]*\]")
_SPEC_DIGESTS = re.compile(r'string specDigests = """[^"]*"""')


def _text(path: Path, mask: list[str] | None) -> str:
    if path.suffix in (".usda", ".usdc", ".usd"):
        from pxr import Sdf

        layer = Sdf.Layer.OpenAsAnonymous(str(path))
        if "fingerprints" in (mask or ()):  # another fingerprint format: compare all but them
            data = dict(layer.customLayerData)
            data.pop("usdprobe:fingerprints", None)
            layer.customLayerData = data
        text = layer.ExportToString()
    else:
        text = path.read_text(errors="replace")
    if "fingerprint-keys" in (mask or ()):
        text = _KEYS.sub("double[] keys = [...]", text)
    if "spec-digests" in (mask or ()):
        text = _SPEC_DIGESTS.sub('string specDigests = """..."""', text)
    return text


def _timings_free(path: Path) -> str:
    """A JSON report without its timings (they differ run to run)."""
    import json

    data = json.loads(path.read_text())
    if isinstance(data, dict):
        data.pop("timings", None)
    return json.dumps(data, indent=1, sort_keys=True)


def run_case(exe: str, args: list[str], out: Path) -> tuple[int, str]:
    argv = [a.replace("{out}", str(out)) for a in args]
    done = subprocess.run([exe, *argv], capture_output=True, text=True, cwd=out.parent)
    if out.suffix == ".json":
        out.write_text(done.stdout)
    return done.returncode, done.stderr.strip().splitlines()[-1:] and done.stderr.strip().splitlines()[-1]


def compare(old: Path, new: Path, mask: list[str] | None) -> list[str]:
    """Files that differ between two trees (texture folders included)."""
    differ = []
    names = sorted({p.relative_to(old) for p in old.rglob("*") if p.is_file()}
                   | {p.relative_to(new) for p in new.rglob("*") if p.is_file()})
    for rel in names:
        a, b = old / rel, new / rel
        if not a.exists() or not b.exists():
            differ.append(f"{rel}: only in {'new' if b.exists() else 'old'}")
        elif a.suffix == ".json":
            if _timings_free(a) != _timings_free(b):
                differ.append(f"{rel}: JSON differs")
        elif not filecmp.cmp(a, b, shallow=False):
            if a.suffix in (".usda", ".usdc", ".usd") and _text(a, mask) == _text(b, mask):
                differ.append(f"{rel}: bytes differ, text equal{' (masked)' if mask else ''}")
            else:
                differ.append(f"{rel}: differs")
    return differ


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old", required=True, help="the old usdprobe executable (installed)")
    parser.add_argument("--new", required=True, help="the new usdprobe executable")
    parser.add_argument("--work", default="/tmp/usdprobe-compare", help="where outputs go")
    parser.add_argument("--only", default="", help="cases whose name contains this")
    parser.add_argument("--mask", action="append",
                        choices=["fingerprint-keys", "spec-digests", "fingerprints"],
                        help="blank this before comparing usd text (repeatable): the urp "
                             "fingerprints' probe keys column, or the input layers' prim-spec "
                             "digests (their field order varies run to run before 2026-12-24), or "
                             "the fingerprints whole (another fingerprint format)")
    args = parser.parse_args()
    args.old, args.new = (str(Path(e).resolve()) if "/" in e else e for e in (args.old, args.new))
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    failures = 0
    selected = [c for c in cases() if args.only in c[0]]
    for name, argv, suffix in selected:
        results = []
        for side, exe in (("old", args.old), ("new", args.new)):
            folder = work / side / name
            folder.mkdir(parents=True)
            results.append(run_case(exe, argv, folder / f"out{suffix}"))
        if results[0][0] != results[1][0]:
            print(f"{name}: exit {results[0][0]} (old) vs {results[1][0]} (new): {results}")
            failures += 1
            continue
        differ = compare(work / "old" / name, work / "new" / name, args.mask)
        real = [d for d in differ if not d.endswith("text equal") and "(masked)" not in d]
        status = "DIFFERS" if real else ("equal" if not differ else "equal (" + "; ".join(differ) + ")")
        print(f"{name}: {status}" + ("".join(f"\n    {d}" for d in real) if real else ""))
        failures += bool(real)
    print(f"{len(selected) - failures} of {len(selected)} cases equal")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
