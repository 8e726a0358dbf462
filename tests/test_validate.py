"""usdprobe validate: every SPEC §7 code on its sample, clean samples, stock validators, and the
internal-error policy (real USD stages; no mocks)."""

from __future__ import annotations

import pytest
from conftest import SAMPLES

from usdprobe.validation import checks
from usdprobe.validation.facts import CheckOptions
from usdprobe.validation.files import text_report, validate_files
from usdprobe.validation.findings import INTERNAL_ERROR, Finding, summarise
from usdprobe.validation.registry import CHECKS, Check

BAD = SAMPLES / "bad"
CLEAN = SAMPLES / "clean"

# Each bad sample trips exactly its code, on these paths (SPEC §7).
EXPECTED = {
    "RP001": {"/World/Probe.reflectionProbe:boxSize"},
    "RP002": {"/World/Probe.reflectionProbe:blendDistance"},
    "RP003": {"/World/Probe.reflectionProbe:blendDistance"},
    "RP004": {"/World/Probe.reflectionProbe:cubemap"},
    "RP005": {"/World/Probe.reflectionProbe:cubemap"},
    "RP006": {"/World/Probe.reflectionProbe:cubemap"},
    "RP007": {"/World/Probe.reflectionProbe:cubemap"},
    "RP008": {"/World/Probe"},
    "RP009": {"/World/Probe.reflectionProbe:blendDistance"},
    "RP010": {"/World/ProbeA", "/World/ProbeB"},
    "RP011": {"/World/Probe"},
    "RP012": {"/World/Floor.primvars:reflectionProbe:weights"},
    "RP013": {"/World/Floor"},
    "RP014": {"/World/Far"},
    "RP015": {"/World/Broken"},
    "RP016": {"/World/Probe"},
    "RP017": {"/World/Probe.reflectionProbe:boxOffset"},
    "RP018": {"/World/Probe.reflectionProbe:falloff"},
    "RP019": {"/World/Probe.reflectionProbe:shape"},
    "RP020": {"/World/Card"},
    "RP021": {"/World/P127"},
}
RULE_OF = {"RP017": "eevee", "RP021": "eevee"}  # validated with --rule (the others: the default, urp)
SEVERITY = {"RP003": "warning", "RP004": "warning", "RP010": "warning", "RP011": "warning",
            "RP014": "info", "RP016": "warning", "RP017": "warning", "RP018": "info",
            "RP020": "warning", "RP021": "warning"}


def bad_sample(code: str):
    (path,) = BAD.glob(f"{code}_*.usda")
    return path


def moved_text(code: str) -> str:
    """A bad sample's text with its cubemap path made absolute (to be written elsewhere)."""
    return bad_sample(code).read_text().replace(
        "@../cubemaps/room.exr@", f"@{(SAMPLES / 'cubemaps' / 'room.exr').as_posix()}@")


# usd-core's MissingReferenceValidator posts a Tf warning for each missing asset it reports.
MISSING_ASSET = pytest.mark.usd_diagnostics_expected
CODES = [pytest.param(c, marks=MISSING_ASSET) if c == "RP005" else c for c in sorted(EXPECTED)]


def test_every_code_has_one_bad_sample_and_one_check():
    assert sorted(CHECKS) == sorted(EXPECTED) == [f"RP{i:03d}" for i in range(1, 22)]
    for code in EXPECTED:
        bad_sample(code)
        assert CHECKS[code].severity == SEVERITY.get(code, "error")
        assert CHECKS[code].summary, f"{code} has no docstring"


@pytest.mark.parametrize("code", CODES)
def test_bad_sample_reports_exactly_its_code(code):
    result = validate_files([str(bad_sample(code))], check_bake=True, rule=RULE_OF.get(code))
    assert not result.unopened
    assert {f.code for f in result.findings} == {code}, result.findings
    assert {f.path for f in result.findings} == EXPECTED[code]
    assert all(f.severity == SEVERITY.get(code, "error") for f in result.findings)
    assert all(f.file == str(bad_sample(code)) for f in result.findings)


def test_stale_binding_is_only_checked_with_check_bake():
    assert validate_files([str(bad_sample("RP013"))]).findings == []


@MISSING_ASSET
def test_messages_name_the_value_and_what_is_valid():
    (f,) = validate_files([str(bad_sample("RP003"))]).findings
    assert f.message == ("blendDistance 1.5 is more than half the smallest box side (2): the probe "
                         "never reaches full weight (at most 0.67 at the centre); use ≤ 1")
    assert "1.5" in f.message and "(2)" in f.message and "use ≤ 1" in f.message
    (f,) = validate_files([str(bad_sample("RP005"))]).findings
    assert "missing_cubemap.exr" in f.message and str(BAD / "missing_cubemap.exr") in f.message
    (f,) = validate_files([str(bad_sample("RP009"))]).findings
    assert "double" in f.message and "float" in f.message


CLEAN_FILES = sorted(CLEAN.glob("*.usd*")) + [SAMPLES / "room.usda"]


@pytest.mark.parametrize("path", CLEAN_FILES, ids=lambda p: p.name)
def test_clean_samples_report_no_error(path):
    result = validate_files([str(path)], check_bake=True)
    assert result.summary["error"] == 0, result.findings
    assert result.exit_code() == 0


def test_clean_samples_have_no_findings_at_all():
    result = validate_files([str(p) for p in sorted(CLEAN.glob("*.usd*"))], check_bake=True)
    assert result.findings == []


def test_room_warns_about_left_and_right_and_the_scaled_sofa():
    result = validate_files([str(SAMPLES / "room.usda")])
    assert {(f.code, f.path) for f in result.findings} == {
        ("RP010", "/World/Probes/Left"), ("RP010", "/World/Probes/Right"),
        ("RP011", "/World/Probes/SofaRig/Sofa")}
    assert result.exit_code(strict=True) == 1
    # SofaRig scales by (2, 1.5, 2): Unity would take boxSize (1.3, 0.8, 0.6) as world units.
    (sofa,) = [f for f in result.findings if f.code == "RP011"]
    assert "from /World/Probes/SofaRig" in sofa.message and "1.3 × 0.8 × 0.6" in sofa.message
    assert "2.6 × 1.2 × 1.2" in sofa.message and "--scale ignore" in sofa.message
    # With --scale ignore the bake already does what Unity does: no scale warning.
    ignore = validate_files([str(SAMPLES / "room.usda")], scale="ignore")
    assert "RP011" not in {f.code for f in ignore.findings}
    # The cubemaps are described (layout, face size, colour space), not reported.
    notes = {n.path: n.description for n in result.cubemaps}
    assert notes["/World/Probes/Right.reflectionProbe:cubemap"].startswith("vertical cross, 96×128")
    assert "srgb_rec709 (from file)" in notes["/World/Probes/SofaRig/Sofa.reflectionProbe:cubemap"]
    assert "lin_rec709 (from metadata)" in notes["/World/Probes/Cabinet.reflectionProbe:cubemap"]


def test_rotation_honor_accepts_a_rotated_probe():
    assert validate_files([str(bad_sample("RP011"))], rotation="honor").findings == []


def test_sheared_probe_is_reported_even_when_rotation_is_honoured(tmp_path):
    text = moved_text("RP011").replace(
        'float xformOp:rotateY = 30', 'matrix4d xformOp:transform = ((1, 0, 0, 0), (0.5, 1, 0, 0), '
        '(0, 0, 1, 0), (0, 1, 0, 1))').replace('"xformOp:translate", "xformOp:rotateY"',
                                               '"xformOp:transform"')
    path = tmp_path / "sheared.usda"
    path.write_text(text)
    (f,) = validate_files([str(path)], rotation="honor").findings
    assert (f.code, f.path) == ("RP011", "/World/Probe") and "sheared" in f.message


def test_binding_sum_and_targets_are_checked(tmp_path):
    text = moved_text("RP012").replace(
        "float[] primvars:reflectionProbe:weights = [1, 1, 1] (",
        "float[] primvars:reflectionProbe:weights = [0.8] (").replace(
        'interpolation = "vertex"', 'interpolation = "constant"').replace(
        "skyWeight = [0]", "skyWeight = [0.5]")
    path = tmp_path / "sum.usda"
    path.write_text(text)
    (f,) = validate_files([str(path)]).findings
    assert f.code == "RP012" and "1.3 > 1" in f.message
    path.write_text(text.replace("</World/Probe>", "</World/Floor>").replace("[0.5]", "[0]"))
    (f,) = validate_files([str(path)]).findings
    assert (f.code, f.path) == ("RP012", "/World/Floor.reflectionProbe:probes")
    assert "without ReflectionProbeAPI" in f.message


def test_a_check_that_raises_is_one_internal_error_and_the_rest_still_run(monkeypatch):
    def explode(prim, facts):
        """Raises on one prim (a stand-in for a check bug)."""
        if prim.GetName() == "ProbeB":
            raise ZeroDivisionError("odd prim")
        return iter(())

    monkeypatch.setitem(CHECKS, "RP999", Check("RP999", "Explode", "error", "probe", explode))
    result = validate_files([str(bad_sample("RP010"))])
    internal = [f for f in result.findings if f.code == INTERNAL_ERROR]
    assert len(internal) == 1
    assert internal[0].path == "/World/ProbeB" and "ZeroDivisionError: odd prim" in internal[0].message
    assert {f.path for f in result.findings if f.code == "RP010"} == EXPECTED["RP010"]
    assert result.exit_code() == 1


@pytest.mark.usd_diagnostics_expected
def test_stock_validators_report_with_their_own_names(tmp_path):
    path = tmp_path / "broken.usda"
    path.write_text('''#usda 1.0
(
    defaultPrim = "World"
)
def Xform "World"
{
    def "Prop" (prepend references = @./missing_prop.usda@) {}
    def Mesh "Quad"
    {
        int[] faceVertexCounts = [3, 3]
        int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)]
        uniform token subsetFamily:materialBind:familyType = "partition"
        def GeomSubset "Half"
        {
            uniform token elementType = "face"
            uniform token familyName = "materialBind"
            int[] indices = [0]
        }
    }
}
''')
    result = validate_files([str(path)])
    codes = {f.code for f in result.findings}
    assert "usdValidation:CompositionErrorTest.CompositionError" in codes
    assert any(c.startswith("usdUtilsValidators:MissingReferenceValidator") for c in codes)
    assert any(c.startswith("usdGeomValidators:SubsetFamilies") for c in codes)
    assert result.exit_code() == 1


def test_summary_and_text_report():
    result = validate_files([str(bad_sample("RP010")), str(bad_sample("RP001"))])
    assert result.summary == {"error": 1, "warning": 2, "info": 0}
    lines = text_report(result).splitlines()
    assert lines[0] == str(bad_sample("RP010"))
    assert lines[1] == "  /World/ProbeA"
    assert lines[2].startswith("    RP010 warning /World/ProbeA: overlaps /World/ProbeB")
    assert lines[-1] == "1 error(s), 2 warning(s), 0 info in 2 file(s)"


def test_findings_are_frozen_records():
    f = Finding("a.usda", "RP001", "error", "/P", "m")
    with pytest.raises(AttributeError):
        f.code = "RP002"
    with pytest.raises(ValueError):
        Finding("a.usda", "RP001", "fatal", "/P", "m")
    assert summarise([f, f]) == {"error": 2, "warning": 0, "info": 0}


def test_unknown_rotation_is_a_usage_error():
    from usdprobe.errors import UsageError

    with pytest.raises(UsageError, match="unknown rotation mode 'sideways'; available: ignore, honor"):
        CheckOptions(rotation="sideways")
    assert checks.CHECKS["RP013"].needs_bake


def test_rp004_says_what_forward_plus_does_without_a_cubemap():
    (f,) = [f for f in validate_files([str(bad_sample("RP004"))]).findings if f.code == "RP004"]
    assert "usdprobe still bakes it" in f.message and "Forward+ skips" in f.message


@pytest.mark.parametrize("value", ["inf", "nan", "-inf"])
def test_rp002_reports_a_non_finite_blend_distance_and_rp003_stays_quiet(tmp_path, value):
    # SPEC §7 v2: a non-finite blend distance is RP002 (an error), never RP003.
    text = moved_text("RP002")
    path = tmp_path / "blend.usda"
    import re

    path.write_text(re.sub(r"float reflectionProbe:blendDistance = [^\n]+",
                           f"float reflectionProbe:blendDistance = {value}", text))
    findings = validate_files([str(path)]).findings
    codes = {f.code for f in findings}
    assert "RP002" in codes and "RP003" not in codes
    (f,) = [f for f in findings if f.code == "RP002"]
    assert "not a finite number" in f.message


def test_rp003_follows_the_scale_mode(tmp_path):
    # The room's Sofa probe: boxSize (1.3, 0.8, 0.6), blend 0.25, under SofaRig's scale
    # (2, 1.5, 2): world (2.6, 1.2, 1.2), half the smallest 0.6 ≥ 0.25: quiet. With
    # --scale ignore the box is (1.3, 0.8, 0.6): half of 0.6 is 0.3 ≥ 0.25: quiet too; a
    # blend of 0.35 is then too large (> 0.3) though fine with the scale honoured (≤ 0.6).
    path = tmp_path / "room.usda"
    path.write_text(f"""#usda 1.0
(subLayers = [@{(SAMPLES / "room.usda").as_posix()}@])
over "World"
{{
    over "Probes"
    {{
        over "SofaRig"
        {{
            over "Sofa"
            {{
                float reflectionProbe:blendDistance = 0.35
            }}
        }}
    }}
}}
""")
    honor = validate_files([str(path)])
    ignore = validate_files([str(path)], scale="ignore")
    sofa = "/World/Probes/SofaRig/Sofa.reflectionProbe:blendDistance"
    assert ("RP003", sofa) not in {(f.code, f.path) for f in honor.findings}
    assert ("RP003", sofa) in {(f.code, f.path) for f in ignore.findings}
