"""The wheel carries the USD plugin and works from a fresh environment, away from the checkout.

One wheel is built per session (pip, the hatchling backend, no build isolation) and installed
with ``--no-deps`` into a new venv that sees the running environment's packages (usd-core,
numpy, ...) but not the checkout; the checks then run in that venv's interpreter with ``-I``
from a scratch folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import tarfile
import textwrap
import venv
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

SCENE_USDA = """\
#usda 1.0

def Xform "Probe" (
    prepend apiSchemas = ["ReflectionProbeAPI"]
)
{
    float3 reflectionProbe:boxSize = (4, 5, 6)
}

def Xform "Applied"
{
}
"""

CHECK_SCRIPT = """
import json, sys, warnings
warnings.simplefilter("error")  # a registration warning fails the check
import usdprobe
from pathlib import Path
from pxr import Plug, Usd

heavy = sorted(m for m in ("numpy", "OpenImageIO", "colour", "jinja2") if m in sys.modules)
usdprobe.plugin.ensure_registered()
stage = Usd.Stage.Open(sys.argv[1])
probe = stage.GetPrimAtPath("/Probe")
applied = stage.GetPrimAtPath("/Applied")
applied.ApplyAPI("ReflectionProbeAPI")
names = ["reflectionProbe:importance", "reflectionProbe:blendDistance",
         "reflectionProbe:boxSize", "reflectionProbe:boxOffset",
         "reflectionProbe:boxProjection", "reflectionProbe:intensity",
         "reflectionProbe:cubemap"]

def plain(v):
    return list(v) if hasattr(v, "__len__") else v

print(json.dumps({
    "file": usdprobe.__file__,
    "version": usdprobe.__version__,
    "plugin_path": usdprobe.plugin_path(),
    "resource": Plug.Registry().GetPluginWithName("usdprobe").resourcePath,
    "sys_path": sys.path,
    "heavy_modules": heavy,
    "probe_has_api": probe.HasAPI("ReflectionProbeAPI"),
    "probe_box": plain(probe.GetAttribute("reflectionProbe:boxSize").Get()),
    "applied": {n: plain(applied.GetAttribute(n).Get()) for n in names},
    "binding": Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(
        "ReflectionProbeBindingAPI") is not None,
}))
"""


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    proc = subprocess.run(
        cmd, check=False, cwd=cwd, env=env, capture_output=True, text=True, timeout=180
    )
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _clean_env() -> dict[str, str]:
    drop = ("PXR_PLUGINPATH_NAME", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")
    return {k: v for k, v in os.environ.items() if k not in drop}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    _run(
        [
            sys.executable, "-m", "pip", "wheel", ".", "--no-deps", "--no-build-isolation",
            "--disable-pip-version-check", "-q", "-w", str(out),
        ],
        cwd=REPO_ROOT,
        env=_clean_env(),
    )  # fmt: skip
    (built,) = out.glob("usdprobe-0.1.0-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel installed; returns its interpreter."""
    env_dir = tmp_path_factory.mktemp("venv") / "env"
    venv.EnvBuilder(system_site_packages=True, with_pip=False, symlinks=os.name != "nt").create(
        env_dir
    )
    python = env_dir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    site = Path(
        _run(
            [str(python), "-I", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            cwd=env_dir,
            env=_clean_env(),
        ).strip()
    )
    # --system-site-packages reaches the *base* interpreter only; when the tests run inside a
    # venv, usd-core & co live in that venv, so expose its site-packages too (a plain path
    # entry: the running environment's .pth files, e.g. an editable usdprobe, stay inactive).
    running = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_running_env.pth").write_text("\n".join(sorted(running)) + "\n", encoding="utf-8")
    _run(
        [
            str(python), "-m", "pip", "install", "--no-deps", "--no-index", "--ignore-installed",
            "--disable-pip-version-check", "-q", str(wheel),
        ],
        cwd=env_dir,
        env=_clean_env(),
    )  # fmt: skip
    return python


def test_wheel_contents(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        pluginfo = json.loads(zf.read("usdprobe/plugInfo/plugInfo.json"))
        entry_points = zf.read("usdprobe-0.1.0.dist-info/entry_points.txt").decode()
        metadata = zf.read("usdprobe-0.1.0.dist-info/METADATA").decode()
    for member in (
        "usdprobe/__init__.py",
        "usdprobe/plugin.py",
        "usdprobe/errors.py",
        "usdprobe/schema_gen.py",
        "usdprobe/plugInfo/plugInfo.json",
        "usdprobe/schema/generatedSchema.usda",
        "usdprobe/schema/schema.usda",
        "usdprobe/usdview_plugin/plugInfo.json",
        "usdprobe/usdview_plugin/__init__.py",
        "usdprobe/usdview_plugin/commands.py",
        # usdprobe view: the page template and the three.js it inlines, with its licence
        "usdprobe/view/page.html",
        "usdprobe/view/page.js",
        "usdprobe/view/vendor/three.core.min.js",
        "usdprobe/view/vendor/three.module.min.js",
        "usdprobe/view/vendor/OrbitControls.js",
        "usdprobe/view/vendor/LICENSE",
    ):
        assert member in names, f"{member} missing from {wheel.name}"
    assert not any(n.startswith(("tests/", "schema/", "plugInfo/", "docs/")) for n in names)
    assert not any("/docs/" in f"/{n}" for n in names), "the docs are not shipped in the wheel"
    (plugin,) = pluginfo["Plugins"]
    assert (plugin["Name"], plugin["Root"], plugin["ResourcePath"]) == ("usdprobe", "..", "schema")
    assert "usdprobe = usdprobe.cli:main" in entry_points
    for requirement in ("usd-core>=26.5", "numpy>=1.26", "colour-science>=0.4.4"):
        assert f"Requires-Dist: {requirement}" in metadata
    assert "requires-dist: openimageio>=3.0" in metadata.lower()
    assert "Requires-Python: >=3.11" in metadata
    assert "Project-URL: Documentation, https://usdprobe.readthedocs.io/" in metadata


def test_installed_wheel_registers_from_the_package(installed: Path, tmp_path: Path) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text(SCENE_USDA, encoding="utf-8")
    script = tmp_path / "check.py"
    script.write_text(textwrap.dedent(CHECK_SCRIPT), encoding="utf-8")
    out = _run([str(installed), "-I", str(script), str(scene)], cwd=tmp_path, env=_clean_env())
    result = json.loads(out.strip().splitlines()[-1])

    env_dir = installed.parent.parent.resolve()
    package = Path(result["file"]).resolve().parent
    assert package.is_relative_to(env_dir), f"imported {result['file']}, not the venv's copy"
    assert not package.is_relative_to(REPO_ROOT.resolve())
    assert not any(Path(p).resolve() == REPO_ROOT.resolve() for p in result["sys_path"] if p)
    assert result["version"] == "0.1.0"

    plugin_path = Path(result["plugin_path"]).resolve()
    assert plugin_path == package / "plugInfo"
    assert (plugin_path / "plugInfo.json").is_file()
    assert (package / "schema" / "generatedSchema.usda").is_file()
    assert Path(result["resource"]).resolve() == package / "schema"

    assert result["heavy_modules"] == [], "import usdprobe pulled in heavy modules"
    assert result["probe_has_api"] is True
    assert result["probe_box"] == [4.0, 5.0, 6.0]
    assert result["applied"] == {
        "reflectionProbe:importance": 1,
        "reflectionProbe:blendDistance": 1.0,
        "reflectionProbe:boxSize": [10.0, 10.0, 10.0],
        "reflectionProbe:boxOffset": [0.0, 0.0, 0.0],
        "reflectionProbe:boxProjection": False,
        "reflectionProbe:intensity": 1.0,
        "reflectionProbe:cubemap": None,
    }
    assert result["binding"] is True

    scripts = installed.parent
    assert (scripts / ("usdprobe.exe" if os.name == "nt" else "usdprobe")).is_file()


def test_installed_plugin_path_works_without_importing_usdprobe(
    installed: Path, tmp_path: Path
) -> None:
    """A host (usdview, a DCC) only sets PXR_PLUGINPATH_NAME to the installed plugin folder."""
    plugin_path = _run(
        [str(installed), "-I", "-c", "import usdprobe; print(usdprobe.plugin_path())"],
        cwd=tmp_path,
        env=_clean_env(),
    ).strip()
    code = (
        "import sys\n"
        "from pxr import Usd\n"
        "stage = Usd.Stage.CreateInMemory()\n"
        "prim = stage.DefinePrim('/P', 'Xform')\n"
        "assert prim.ApplyAPI('ReflectionProbeAPI')\n"
        "assert prim.GetAttribute('reflectionProbe:boxSize').Get() == (10, 10, 10)\n"
        "assert 'usdprobe' not in sys.modules\n"
        "print('ok')\n"
    )
    out = _run(
        [str(installed), "-I", "-c", code],
        cwd=tmp_path,
        env={**_clean_env(), "PXR_PLUGINPATH_NAME": plugin_path},
    )
    assert out.strip() == "ok"


def test_sdist_contents(tmp_path: Path) -> None:
    _run(
        [sys.executable, "-m", "build", "--sdist", "--no-isolation", "--outdir", str(tmp_path)],
        cwd=REPO_ROOT,
        env=_clean_env(),
    )
    (sdist,) = tmp_path.glob("usdprobe-0.1.0.tar.gz")
    with tarfile.open(sdist) as tf:
        names = {n.split("/", 1)[1] for n in tf.getnames() if "/" in n}
    for member in (
        "pyproject.toml",
        "schema/schema.usda",
        "schema/generatedSchema.usda",
        "plugInfo/plugInfo.json",
        "usdprobe/__init__.py",
        "usdprobe/plugin.py",
        "tests/test_schema.py",
        "tests/test_packaging.py",
        "docs/index.md",
        "docs/conf.py",
    ):
        assert member in names, f"{member} missing from {sdist.name}"
    if (REPO_ROOT / "README.md").is_file():
        assert "README.md" in names
