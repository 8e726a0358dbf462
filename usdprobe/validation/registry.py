"""The check registry: a check is a small function whose docstring is its user-facing text,
registered under its SPEC §7 code; running one turns its issues into findings.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pxr import Usd

from .facts import CheckOptions, Issue, StageFacts
from .findings import ERROR, INTERNAL_ERROR, Finding

# Which prims a check sees: "probe", "binding", "schema" (either API), "mesh" (renderable
# meshes) or "item" (every bake item: meshes, native instance roots, PointInstancers).
Scope = str


@dataclass(frozen=True, slots=True)
class Check:
    """One SPEC §7 code. ``stage_wide`` checks compare a prim with the rest of the stage."""

    code: str
    name: str  # the UsdValidation error name, e.g. "NonPositiveBoxSize"
    severity: str
    scope: Scope
    run: Callable[[Usd.Prim, StageFacts], Iterable[Issue]]
    stage_wide: bool = False
    needs_bake: bool = False  # only with --check-bake (keyword usdprobe-check-bake)

    @property
    def description(self) -> str:
        return inspect.cleandoc(self.run.__doc__ or "")

    @property
    def summary(self) -> str:
        return " ".join(self.description.split("\n\n")[0].split())


#: Every check by its code (``"RP001"`` …), in the order registered (`check` adds one).
CHECKS: dict[str, Check] = {}


def check(code: str, name: str, severity: str, scope: Scope, *, stage_wide: bool = False,
          needs_bake: bool = False):
    """Register the decorated function as check ``code``."""
    def register(fn):
        CHECKS[code] = Check(code, name, severity, scope, fn, stage_wide, needs_bake)
        return fn
    return register


def scope_prims(scope: Scope, facts: StageFacts) -> list[Usd.Prim]:
    """The prims a check of ``scope`` looks at, as a ValidationContext visits them (active,
    loaded, defined, instance proxies included)."""
    if scope == "mesh":
        return [item.prim for item in facts.meshes.values()]
    if scope == "item":
        return [item.prim for item in facts.items.values()]
    return facts.scoped()[scope]


def run_check(chk: Check, prim: Usd.Prim, facts: StageFacts, file: str) -> list[Finding]:
    """The findings of one check on one prim; an exception becomes one internal-error finding."""
    try:
        return [Finding(file, chk.code, chk.severity, path, message)
                for path, message in chk.run(prim, facts)]
    except Exception as exc:  # a bug or an odd prim: report it and let the other checks run
        return [internal_error(file, chk, str(prim.GetPath()), exc)]


def internal_error(file: str, chk: Check, path: str, exc: BaseException) -> Finding:
    return Finding(file, INTERNAL_ERROR, ERROR, path,
                   f"check {chk.code} ({chk.name}) failed on this prim with "
                   f"{type(exc).__name__}: {exc}; this prim was not fully checked (the other "
                   "checks ran). This is a usdprobe bug: please report it with the file.")


def active_checks(options: CheckOptions) -> list[Check]:
    return [c for c in CHECKS.values() if options.check_bake or not c.needs_bake]
