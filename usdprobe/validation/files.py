"""Validating files: open each input, run the RP checks and the stock USD validators that apply,
and return the findings (SPEC §7). Rendering and exit codes are the CLI's.

A file that cannot be opened is recorded in `ValidationResult.unopened` (the exit-2 condition),
and the other files are still validated. Stock validators that report what an RP check already
reports (an unresolvable cubemap, a wrongly typed schema attribute) are left out, so each
problem is reported once.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from pxr import Sdf, Usd, UsdValidation

from ..errors import UsdProbeError
from . import checks  # noqa: F401  (fills the registry)
from .facts import CheckOptions, StageFacts
from .findings import ERROR, WARNING, Finding, summarise
from .registry import active_checks, internal_error, run_check, scope_prims
from .usd_registry import finding_from_error

# Stock validators of usd-core that bear on a probe setup: composition and missing assets (what
# the bake would not see), and GeomSubset families (faces a bake weighs per point regardless).
STOCK_VALIDATORS = (
    "usdValidation:CompositionErrorTest",
    "usdValidation:AttributeTypeMismatch",
    "usdUtilsValidators:MissingReferenceValidator",
    "usdGeomValidators:SubsetFamilies",
    "usdGeomValidators:SubsetParentIsImageable",
)
# Stock validator -> the RP code that already reports the same problem, more precisely.
_COVERED_BY = {
    "usdUtilsValidators:MissingReferenceValidator": "RP005",
    "usdValidation:AttributeTypeMismatch": "RP009",
}
_SUBJECT = re.compile(r"'([^']+)'|<([^>]+)>")


@dataclass(frozen=True, slots=True)
class CubemapNote:
    """What a probe's (readable) cubemap is: for people, not a finding."""

    file: str
    path: str
    description: str


@dataclass(slots=True)
class ValidationResult:
    """What `validate_files` found: the files it validated, their findings, a note per
    readable cubemap, and the inputs it could not open (file, why)."""

    files: list[str] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)
    cubemaps: list[CubemapNote] = field(default_factory=list)
    unopened: list[tuple[str, str]] = field(default_factory=list)  # (file, why)

    @property
    def summary(self) -> dict[str, int]:
        return summarise(self.findings)

    def exit_code(self, strict: bool = False) -> int:
        """2 a file could not be opened; 1 errors (or warnings with ``strict``); else 0."""
        if self.unopened:
            return 2
        counts = self.summary
        if counts[ERROR] or (strict and counts[WARNING]):
            return 1
        return 0

    def to_json(self) -> dict:
        """``{"findings": [...], "summary": {...}}`` exactly as SPEC §7 says."""
        return {"findings": [f.to_json() for f in self.findings], "summary": self.summary}


Progress = Callable[[int, int], None]  # (prims checked, prims to check) of the current file


def validate_files(paths: Sequence[str], strict: bool = False, check_bake: bool = False,
                   rotation: str = "ignore", scale: str = "honor",
                   rule: str | None = None, uv: str | None = None,
                   progress: Progress | None = None) -> ValidationResult:
    """Validate every file in ``paths``; see `ValidationResult.exit_code` (``strict`` is kept
    for the caller's exit code only). ``uv`` checks that UV set for texture mode (RP020) on
    every file, whether or not a texture bake is recorded. ``progress`` is told how far each
    file's checks are."""
    from ..sink.layers import open_layer, open_stage

    options = CheckOptions(rotation=rotation, check_bake=check_bake, scale=scale, rule=rule,
                           uv=uv)
    result = ValidationResult(files=list(paths))
    for path in paths:
        try:
            stage = open_stage(open_layer(path))
        except UsdProbeError as exc:
            result.unopened.append((path, str(exc)))
            continue
        findings, notes = validate_stage(stage, path, options, progress)
        result.findings.extend(findings)
        result.cubemaps.extend(notes)
    return result


def validate_stage(stage: Usd.Stage, file: str = "", options: CheckOptions | None = None,
                   progress: Progress | None = None) -> tuple[list[Finding], list[CubemapNote]]:
    """Findings of the RP checks and the stock validators on ``stage``, sorted by path."""
    facts = StageFacts(stage, options or CheckOptions())
    findings: list[Finding] = []
    scoped = []
    for chk in active_checks(facts.options):
        try:
            scoped.append((chk, scope_prims(chk.scope, facts)))
        except Exception as exc:  # the stage itself trips the reader: one finding, go on
            findings.append(internal_error(file, chk, "/", exc))
    total, done = sum(len(prims) for _, prims in scoped), 0
    for chk, prims in scoped:
        for i, prim in enumerate(prims):
            findings.extend(run_check(chk, prim, facts, file))
            if progress is not None and not i % 256:  # the bar redraws itself no faster
                progress(done + i, total)
        done += len(prims)
        if progress is not None:
            progress(done, total)
    findings.extend(_not_covered(stock_findings(stage, file), findings))
    findings.sort(key=lambda f: (prim_of(f.path), f.path, f.code))
    notes = [CubemapNote(file, f"{path}.reflectionProbe:cubemap", info.describe())
             for path, (_, info) in sorted(facts.cubemaps.items()) if hasattr(info, "describe")]
    return findings, notes


def stock_findings(stage: Usd.Stage, file: str) -> list[Finding]:
    """The stock validators of `STOCK_VALIDATORS` that this usd-core has, as findings."""
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(n) for n in STOCK_VALIDATORS
                  if registry.GetValidatorMetadata(n) is not None]
    validators = [v for v in validators if v is not None]
    if not validators:
        return []
    try:
        errors = UsdValidation.ValidationContext(validators).Validate(stage)
    except Exception as exc:  # a stock validator failed: say so, keep usdprobe's findings
        return [Finding(file, "internal-error", ERROR, "/",
                        f"the stock USD validators failed with {type(exc).__name__}: {exc}")]
    return [finding_from_error(e, file) for e in errors if not e.HasNoError()]


def _not_covered(stock: Iterable[Finding], ours: list[Finding]) -> list[Finding]:
    """Stock findings minus those an RP finding already reports (same subject)."""
    covering: dict[str, list[Finding]] = {}
    for f in ours:
        if f.code in _COVERED_BY.values():
            covering.setdefault(f.code, []).append(f)
    kept = []
    for finding in stock:
        code = next((c for name, c in _COVERED_BY.items() if finding.code.startswith(name)), None)
        subjects = [a or b for a, b in _SUBJECT.findall(finding.message)]
        if code and any(any(s in (f.path, f.message) or s in f.message for s in subjects)
                        for f in covering.get(code, ())):
            continue
        kept.append(finding)
    return kept


def prim_of(path: str) -> str:
    """The prim part of a finding's path (for grouping): ``/A/B.attr`` -> ``/A/B``."""
    if path == "/" or not Sdf.Path.IsValidPathString(path):
        return path
    return str(Sdf.Path(path).GetPrimPath())


def text_report(result: ValidationResult) -> str:
    """Findings grouped by file and prim, one line per finding, cubemap notes, a summary line.
    One pass over the findings (they come sorted by prim): as cheap as the JSON."""
    by_file: dict[str, dict[str, list[str]]] = {file: {} for file in result.files}
    for f in result.findings:
        by_file.setdefault(f.file, {}).setdefault(prim_of(f.path), []).append(
            f"    {f.code} {f.severity} {f.path}: {f.message}")
    notes: dict[str, dict[str, list[str]]] = {}
    for n in result.cubemaps:
        notes.setdefault(n.file, {}).setdefault(prim_of(n.path), []).append(
            f"    (note) {n.path}: {n.description}")
    unopened = {u[0] for u in result.unopened}
    lines = []
    for file in result.files:
        findings, file_notes = by_file.get(file, {}), notes.get(file, {})
        if not findings and not file_notes:
            if file not in unopened:
                lines.append(f"{file}: no findings")
            continue
        lines.append(file)
        for prim in sorted(findings.keys() | file_notes.keys()):
            lines.append(f"  {prim}")
            lines.extend(findings.get(prim, ()))
            lines.extend(file_notes.get(prim, ()))
    counts = result.summary
    checked = len(result.files) - len(result.unopened)
    tail = f"; {len(result.unopened)} could not be opened" if result.unopened else ""
    lines.append(f"{counts['error']} error(s), {counts['warning']} warning(s), {counts['info']} info "
                 f"in {checked} file(s){tail}")
    return "\n".join(lines)
