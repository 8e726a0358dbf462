"""The docs (README.md and docs/): the site builds in strict mode, every link resolves, every
shell, console and Python block runs on the samples, and the pictures are small and current.

Conventions (``tests/docs_markdown.py``; ``docs/development.md`` says them for writers): a
fenced ``sh`` block runs with ``bash -e`` in a temporary copy of ``samples/`` (a page's blocks
in order, in one folder) and must exit 0, or N after ``<!-- run: exit N -->``; a ``console``
block runs each ``$ `` command and compares its output (``...`` stands for any text); a
``python`` block runs with this interpreter; ``<!-- not run: REASON -->`` before a block skips
it, ``<!-- needs: PROGRAM -->`` runs it where PROGRAM is installed (in CI it must be).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import OpenImageIO as oiio
import pytest
from docs_markdown import (
    DOCS,
    ROOT,
    RUN_LANGUAGES,
    SHOWN_LANGUAGES,
    Block,
    anchors,
    blocks,
    github_slug,
    links,
    pages,
)

IN_CI = bool(os.environ.get("CI"))
BUILDERS = ("sphinx", "myst_parser", "furo")  # the docs extra (the test extra has them too)
IMAGES = DOCS / "images"
MAX_IMAGE_BYTES = 150_000
BLOCK_TIMEOUT = 120  # seconds per block


def _need_builders() -> None:
    missing = [name for name in BUILDERS if importlib.util.find_spec(name) is None]
    if missing:
        message = (f"the docs build needs {', '.join(missing)}: "
                   f"pip install -e '.[docs]' (the test extra has them too)")
        if IN_CI:
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built once with every warning an error (``-W``): broken internal links and
    anchors, pages left out of the toctree, docstrings autodoc cannot render."""
    _need_builders()
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-E", "-b", "html",
         "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
        cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"the strict docs build failed:\n{proc.stderr}\n{proc.stdout}"
    assert "WARNING" not in proc.stderr and "ERROR" not in proc.stderr, proc.stderr
    return out / "html"


def test_the_site_builds_in_strict_mode(site):
    for page in pages()[1:]:
        built = site / page.relative_to(DOCS).with_suffix(".html")
        assert built.is_file(), f"{page.relative_to(ROOT)} was not built"
    for image in IMAGES.glob("*.png"):
        assert (site / "_images" / image.name).is_file(), f"{image.name} is on no page"


def _inventory(site: Path) -> dict[str, set[str]]:
    from sphinx.util.inventory import InventoryFile

    with open(site / "objects.inv", "rb") as f:
        data = InventoryFile.load(f, "", lambda base, uri: uri)
    found = data.data if hasattr(data, "data") else data
    return {kind: set(entries) for kind, entries in dict(found).items()}


API_PACKAGES = ("usdprobe.bake", "usdprobe.core", "usdprobe.validation", "usdprobe.preview",
                "usdprobe.view", "usdprobe.live", "usdprobe.source", "usdprobe.sink", "usdprobe.cli")


def test_the_api_reference_documents_every_public_name(site):
    inventory = _inventory(site)
    python = set().union(*(names for kind, names in inventory.items() if kind.startswith("py:")))
    for package in API_PACKAGES:
        module = importlib.import_module(package)
        assert package in inventory["py:module"]
        missing = [n for n in module.__all__ if f"{package}.{n}" not in python]
        assert not missing, f"{package}: not in the API reference: {missing}"
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from usdprobe_api import top_level_target
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    import usdprobe

    missing = [n for n in usdprobe.__all__ if top_level_target(n) not in python]
    assert not missing, f"usdprobe: top-level names documented nowhere: {missing}"
    for name in ("usdprobe.core.rules", "usdprobe.errors", "usdprobe.plugin"):
        assert name in inventory["py:module"]
    assert "usdprobe.errors.UsdProbeError" in python and "usdprobe.core.rules.unregister" in python


# -- links ------------------------------------------------------------------------------------

def _page_ids() -> list[str]:
    return [str(p.relative_to(ROOT)) for p in pages()]


@pytest.mark.parametrize("page", _page_ids())
def test_links_resolve(page):
    """Internal links reach a file and, with ``#anchor``, one of its headings (GitHub's
    anchors, which the site uses too); external links are well-formed http(s) URLs (no
    network here)."""
    path = ROOT / page
    bad = []
    for line, target in links(path):
        where = f"{page}:{line}: {target}"
        url = urlparse(target)
        if url.scheme:
            if url.scheme == "mailto":
                continue
            if url.scheme not in ("http", "https") or "." not in url.netloc or " " in target:
                bad.append(f"{where}: not a well-formed http(s) URL")
            continue
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / unquote(file_part)).resolve() if file_part else path
        if not linked.exists():
            bad.append(f"{where}: no such file")
            continue
        if not linked.is_relative_to(ROOT):
            bad.append(f"{where}: outside the repository")
        if path.is_relative_to(DOCS) and not linked.is_relative_to(DOCS):
            bad.append(f"{where}: the site holds docs/ only; name the file in `code` instead")
        if anchor:
            if linked.suffix != ".md":
                bad.append(f"{where}: an anchor into a file that is not Markdown")
            elif anchor not in anchors(linked):
                bad.append(f"{where}: no heading with that anchor (has: {sorted(anchors(linked))})")
    assert not bad, "\n".join(bad)


def test_anchors_are_githubs():
    assert github_slug("`hdrp` — Unity HDRP") == "hdrp--unity-hdrp"
    assert github_slug("Engine rules: hdrp, godot, eevee, bevy") == "engine-rules-hdrp-godot-eevee-bevy"
    assert github_slug("Godot 4.5+ Forward+") == "godot-45-forward"
    assert github_slug("The `--json` report") == "the---json-report"
    assert github_slug("Add a [rule](x.md)") == "add-a-rule"
    assert github_slug("read_item and _emphasis_") == "read_item-and-emphasis"


def test_the_readme_keeps_the_ci_test_command():
    """``.ci/run`` runs the line after the README's test-command marker: keep both."""
    awk = ("/<!-- test command/ {found=1; next} found && /^```/ {if (fence++) exit; next} "
           "found && fence {print; exit}")
    command = subprocess.run(["awk", awk, "README.md"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.strip()
    assert command == 'python -m pip install ".[test,clients]" && python -m pytest'
    assert "python -m pip install . && usdprobe bake samples/room.usda -o room.probes.usda" in (
        ROOT / "README.md").read_text(encoding="utf-8")


# -- every command in them runs ----------------------------------------------------------------

def test_every_block_has_a_known_language_and_every_skip_a_reason():
    bad = []
    for page in pages():
        for block in blocks(page):
            if block.language not in RUN_LANGUAGES + SHOWN_LANGUAGES and not block.directive:
                bad.append(f"{block.where}: fence language {block.language!r}; use one of "
                           f"{', '.join(RUN_LANGUAGES + SHOWN_LANGUAGES)}")
            if block.marker == "not run" and not block.argument:
                bad.append(f"{block.where}: '<!-- not run -->' needs a reason")
            if block.marker == "run":
                block.exit_status  # noqa: B018  (raises on a malformed marker)
            if block.language == "console" and not block.text.startswith("$ "):
                bad.append(f"{block.where}: a console block starts with a '$ ' command")
    assert not bad, "\n".join(bad)


def _environment() -> dict[str, str]:
    """The test's environment, with this interpreter's ``python`` and ``usdprobe`` first."""
    env = dict(os.environ)
    bin_dir = str(Path(sys.executable).parent)
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")
    env.pop("USDPROBE_DEBUG", None)
    return env


def _run(args: list[str], cwd: Path, merged: bool = False) -> subprocess.CompletedProcess:
    """``args`` in ``cwd``; with ``merged``, stderr goes into stdout (as a terminal shows both)."""
    return subprocess.run(args, cwd=cwd, env=_environment(), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT if merged else subprocess.PIPE, text=True,
                          timeout=BLOCK_TIMEOUT, check=False, stdin=subprocess.DEVNULL)


def _expected_output(expected: str) -> re.Pattern:
    """A console block's expected output as a pattern: ``...`` in a line is any text, a line
    that is only ``...`` any lines."""
    parts = []
    for line in expected.rstrip("\n").split("\n"):
        if line.strip() == "...":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            parts.append(".*?".join(re.escape(p) for p in line.rstrip().split("...")) + r"[ \t]*\n")
    return re.compile("".join(parts), re.S)


def _console(block: Block, cwd: Path) -> list[str]:
    """Run each ``$ command`` of a console block; the mismatches."""
    problems = []
    commands = re.split(r"^\$ ", block.text, flags=re.M)[1:]
    for chunk in commands:
        command, _, expected = chunk.partition("\n")
        proc = _run(["bash", "-c", command], cwd, merged=True)
        output = "\n".join(line.rstrip() for line in proc.stdout.split("\n")).rstrip("\n") + "\n"
        want = expected.rstrip("\n") + "\n" if expected.strip() else ""
        if proc.returncode != block.exit_status:
            problems.append(f"{block.where}: `{command}` exited {proc.returncode}, not "
                            f"{block.exit_status}:\n{proc.stdout}")
        elif want and not _expected_output(want).fullmatch(output):
            problems.append(f"{block.where}: `{command}` printed\n{output}\ninstead of\n{want}")
    return problems


def _run_block(block: Block, cwd: Path) -> list[str]:
    if block.marker == "needs" and shutil.which(block.argument, path=_environment()["PATH"]) is None:
        if IN_CI:
            return [f"{block.where}: needs {block.argument}, which is not installed"]
        return []
    if block.language == "console":
        return _console(block, cwd)
    script = cwd / f".block-{block.line}.{'py' if block.language == 'python' else 'sh'}"
    script.write_text(block.text, encoding="utf-8")
    try:
        args = [sys.executable, script.name] if block.language == "python" else \
            ["bash", "-e", "-o", "pipefail", script.name]
        proc = _run(args, cwd)
    finally:
        script.unlink()
    if proc.returncode != block.exit_status:
        return [f"{block.where}: exited {proc.returncode}, not {block.exit_status}\n"
                f"--- block\n{block.text}--- stdout\n{proc.stdout}--- stderr\n{proc.stderr}"]
    return []


def _runnable_pages() -> list[str]:
    return [str(p.relative_to(ROOT)) for p in pages() if any(b.runs for b in blocks(p))]


@pytest.mark.parametrize("page", _runnable_pages())
def test_every_command_runs(page, tmp_path):
    """Each page's runnable blocks, in order, in one temporary copy of ``samples/``."""
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    problems = []
    for block in blocks(ROOT / page):
        if block.runs:
            problems += _run_block(block, tmp_path)
    assert not problems, "\n\n".join(problems)


# -- pictures ------------------------------------------------------------------------------------

def test_the_pictures_are_small_and_used():
    used = "\n".join(p.read_text(encoding="utf-8") for p in pages())
    for image in sorted(IMAGES.iterdir()):
        assert image.suffix == ".png", f"{image.name}: only PNG pictures in docs/images"
        size = image.stat().st_size
        assert size < MAX_IMAGE_BYTES, f"{image.name} is {size:,} bytes (at most {MAX_IMAGE_BYTES:,})"
        assert f"images/{image.name}" in used, f"{image.name} is on no page"


def _pixels(path: Path) -> np.ndarray:
    image = oiio.ImageBuf(str(path))
    assert not image.has_error, image.geterror()
    return np.asarray(image.get_pixels(oiio.UINT8))


def test_the_preview_pictures_are_what_the_preview_draws_now(tmp_path, monkeypatch):
    """The committed ``room_preview_RULE.png`` equal a fresh ``usdprobe preview --png`` of the
    sample room (within two 8-bit levels on 99.9 % of the pixels)."""
    sys.path.insert(0, str(DOCS))
    try:
        import make_images
    finally:
        sys.path.remove(str(DOCS))
    from usdprobe.core.rules import RULES

    assert make_images.RULES == tuple(RULES), "docs/make_images.py draws every rule"
    monkeypatch.chdir(tmp_path)
    stale = []
    for rule in make_images.RULES:
        committed = IMAGES / f"room_preview_{rule}.png"
        assert committed.is_file(), f"{committed.name} missing: run python docs/make_images.py"
        fresh = _pixels(make_images.preview_picture(rule, tmp_path / committed.name))
        old = _pixels(committed)
        if old.shape != fresh.shape or np.mean(np.abs(old.astype(int) - fresh) > 2) > 1e-3:
            stale.append(committed.name)
    assert not stale, f"{', '.join(stale)} no longer show what usdprobe preview draws: " \
                      f"run python docs/make_images.py"


# -- the checks themselves catch what they are for ----------------------------------------------

def test_the_strict_build_fails_on_a_broken_anchor(tmp_path):
    """docs/conf.py's settings turn a link to a missing heading into a failed build."""
    _need_builders()
    conf = str(DOCS / "conf.py")
    (tmp_path / "conf.py").write_text(
        f"__file__ = {conf!r}\nexec(compile(open(__file__).read(), __file__, 'exec'), globals())\n",
        encoding="utf-8")
    (tmp_path / "index.md").write_text("# Home\n\n[ok](other.md#a-heading) [broken](other.md#nope)\n\n"
                                       "```{toctree}\nother\n```\n", encoding="utf-8")
    (tmp_path / "other.md").write_text("# Other\n\n## A heading\n", encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           str(tmp_path), str(tmp_path / "_build")],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode != 0
    assert "'nope'" in proc.stderr and "a-heading" not in proc.stderr, proc.stderr


def test_a_failing_block_and_a_wrong_output_are_reported(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("x\n", encoding="utf-8")
    failing = Block(page, 1, "sh", "true\nfalse\necho never\n", None, "")
    assert _run_block(failing, tmp_path) and "exited 1, not 0" in _run_block(failing, tmp_path)[0]
    expected_two = Block(page, 1, "sh", "exit 2\n", "run", "exit 2")
    assert _run_block(expected_two, tmp_path) == []
    console = Block(page, 1, "console", "$ echo one; echo two\none\nthree\n", None, "")
    assert "instead of" in _run_block(console, tmp_path)[0]
    elided = Block(page, 1, "console", "$ echo 'took 0.25 s'; echo done\ntook ... s\ndone\n", None, "")
    assert _run_block(elided, tmp_path) == []
    lines = Block(page, 1, "console", "$ printf 'a\\nb\\nc\\n'\na\n...\n", None, "")
    assert _run_block(lines, tmp_path) == []
    python = Block(page, 1, "python", "raise SystemExit(3)\n", None, "")
    assert "exited 3" in _run_block(python, tmp_path)[0]


def test_links_and_anchors_are_found_outside_code(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Title `code`\n\n## Title `code`\n\nSee [a](b.md#c) and `[not](a link)`.\n\n"
                    "```sh\n# not a heading [nor](a link)\n```\n", encoding="utf-8")
    assert links(page) == [(5, "b.md#c")]
    assert anchors(page) == {"title-code", "title-code-1"}


# -- what the pages claim ----------------------------------------------------------------------

_SIDE_BY_SIDE_PRIMS = {"floor": "/World/Room/Floor", "table top": "/World/Props/Table/Geom",
                       "cabinet top": "/World/Props/Cabinet/Geom", "sofa back": "/World/Props/Sofa/Geom"}


def _cell_weights(cell: str) -> dict[str, str]:
    """``"Left, Right, Room 0.273 each, Table 0.182"`` → {Left: 0.273, Right: 0.273, …}."""
    weights, waiting = {}, []
    for part in cell.split(", "):
        name, _, value = part.removesuffix(" each").partition(" ")
        waiting.append(name)
        if value:
            weights.update({n: value for n in waiting})
            waiting = []
    assert not waiting, f"no weight for {waiting} in {cell!r}"
    return weights


def _weights_near(prim, point: np.ndarray) -> dict[str, str]:
    """The bound weights (probe name or "sky" → 3 digits, those > 5e-4) at the vertex of
    ``prim`` nearest ``point``."""
    from pxr import Usd, UsdGeom

    world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime())
    positions = np.array([world.Transform(p) for p in UsdGeom.Mesh(prim).GetPointsAttr().Get()])
    nearest = int(np.argmin(np.linalg.norm(positions - point, axis=1)))
    primvars = UsdGeom.PrimvarsAPI(prim)
    weights = primvars.GetPrimvar("reflectionProbe:weights")
    values = np.array(weights.Get() or [], dtype=float).reshape(-1, weights.GetElementSize())
    sky = np.array(primvars.GetPrimvar("reflectionProbe:skyWeight").Get(), dtype=float)
    row = values[0 if len(values) == 1 else nearest] if len(values) else []
    targets = prim.GetRelationship("reflectionProbe:probes").GetTargets()
    seen = {t.name: f"{w:.3g}" for t, w in zip(targets, row, strict=True) if w > 5e-4}
    sky_here = sky[0 if len(sky) == 1 else nearest]
    if sky_here > 5e-4:
        seen["sky"] = f"{sky_here:.3g}"
    return seen


def test_the_six_rules_side_by_side_are_what_the_bake_writes():
    """The table of docs/engines.md: each rule's weights at six points of the sample room (the
    vertex nearest each point), to the three digits it gives; the sky is 0 where not given."""
    from pxr import Usd

    from usdprobe import BakeOptions, bake_stage

    text = (DOCS / "engines.md").read_text(encoding="utf-8")
    table = text[text.index("| rule | floor"):].split("\n\n")[0].split("\n")
    header = [c.strip() for c in table[0].strip("|").split("|")][1:]
    points = []
    for label in header:
        name, coordinates = re.fullmatch(r"(.+?) \((.+)\)", label).groups()
        points.append((_SIDE_BY_SIDE_PRIMS[name], np.array([float(v.replace("−", "-"))
                                                             for v in coordinates.split(", ")])))
    rows = table[2:]
    assert len(rows) == 6
    wrong = []
    for row in rows:
        rule, *cells = [c.strip() for c in row.strip("|").split("|")]
        rule = rule.strip("`")
        stage = Usd.Stage.Open(str(ROOT / "samples" / "room.usda"))
        stage.SetEditTarget(stage.GetSessionLayer())  # the bake stays in memory
        bake_stage(stage, BakeOptions(rule=rule))
        for (path, point), cell in zip(points, cells, strict=True):
            seen = _weights_near(stage.GetPrimAtPath(path), point)
            claimed = {n: f"{float(v):.3g}" for n, v in _cell_weights(cell).items()}
            if seen != claimed:
                wrong.append(f"{rule} at {path} {tuple(point)}: the page says {claimed}, the bake {seen}")
    assert not wrong, "\n".join(wrong)
