"""What a bake did, as data: baked prims, skipped prims with reasons, probes, timings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..core.texels import OVERLAP_WARNING_SHARE
from ..source.kinds import ItemKind


@dataclass(frozen=True, slots=True)
class BakedPrim:
    path: str
    kind: ItemKind  # its value is the report's "kind" (mesh, skinnedMesh, instance, pointInstancer)
    points: int  # elements written: points, 1 for an instance root, instances of an instancer
    probes: tuple[str, ...]
    interpolation: str  # of the weights: "vertex", "constant" or "none" (no probe)
    texture: dict | None = None  # texture mode: the asset path and texel counts


@dataclass(frozen=True, slots=True)
class Note:
    """A prim or probe the bake skipped or treated specially, with the reason."""

    path: str
    reason: str


@dataclass(slots=True)
class BakeReport:
    """What a bake did: the prims it baked, skipped (with reasons) and warned about, the probes
    that took part or were excluded, notes, timings and, for an incremental bake, what it
    re-baked. `summary` is the command's summary line, `to_json` its ``--json`` report."""

    rule: str
    rotation: str
    time: float | str
    baked: list[BakedPrim] = field(default_factory=list)
    skipped: list[Note] = field(default_factory=list)
    probes: list[str] = field(default_factory=list)  # probes that took part
    probes_excluded: list[Note] = field(default_factory=list)
    probe_warnings: list[Note] = field(default_factory=list)
    warnings: list[Note] = field(default_factory=list)  # prims baked, but not as they should be
    timings: dict[str, float] = field(default_factory=dict)
    input: str | None = None
    output: str | None = None
    frames: list[float] | None = None  # time codes baked as time samples, if any
    notes: list[str] = field(default_factory=list)  # how the bake treated the stage as a whole
    fingerprints: Any = None  # bake.fingerprints.Fingerprints when asked for (not in the JSON)
    incremental: dict | None = None  # --incremental: items re-baked (by reason) and reused
    scale: str = "honor"  # --scale

    @property
    def probes_used(self) -> list[str]:
        """Probes bound to at least one prim, in stage order."""
        used = {p for prim in self.baked for p in prim.probes}
        return [p for p in self.probes if p in used]

    def to_json(self) -> dict:
        """The ``--json`` report (stable keys; see docs/output-format.md)."""
        return {
            "input": self.input,
            "output": self.output,
            "rule": self.rule,
            "rotation": self.rotation,
            "scale": self.scale,
            "time": self.time,
            "frames": self.frames,
            "counts": {
                "meshes": sum(1 for p in self.baked if p.kind.per_point),
                "skinnedMeshes": sum(1 for p in self.baked if p.kind is ItemKind.SKINNED_MESH),
                "instanceRoots": sum(1 for p in self.baked if p.kind is ItemKind.INSTANCE),
                "pointInstancers": sum(1 for p in self.baked if p.kind is ItemKind.POINT_INSTANCER),
                "baked": len(self.baked),
                "skipped": len(self.skipped),
                "points": sum(p.points for p in self.baked),
                "probes": len(self.probes),
                "probesUsed": len(self.probes_used),
                "probesExcluded": len(self.probes_excluded),
            },
            "prims": [
                {"path": p.path, "kind": str(p.kind), "points": p.points, "probes": list(p.probes),
                 "interpolation": p.interpolation, **({"texture": p.texture} if p.texture else {})}
                for p in self.baked
            ],
            "notes": list(self.notes),
            "warnings": [{"path": n.path, "reason": n.reason} for n in self.warnings],
            "skipped": [{"path": n.path, "reason": n.reason} for n in self.skipped],
            "probes": {
                "used": self.probes_used,
                "excluded": [{"path": n.path, "reason": n.reason} for n in self.probes_excluded],
                "warnings": [{"path": n.path, "reason": n.reason} for n in self.probe_warnings],
            },
            "timings": {k: round(v, 6) for k, v in self.timings.items()},
            **({"incremental": self.incremental} if self.incremental is not None else {}),
        }

    def texture_counts(self) -> tuple[int, int, int] | None:
        """Texture mode: (prims textured, prims that fell back to per-point weights, prims
        whose UVs overlap above the warning share); None for a bake that made no texture
        entry (vertex mode)."""
        entries = [p.texture for p in self.baked if p.texture]
        if not entries:
            return None
        fallbacks = sum(1 for e in entries if "perPoint" in e)
        overlapping = sum(1 for e in entries
                          if e.get("overlappingShare", 0.0) > OVERLAP_WARNING_SHARE)
        return len(entries) - fallbacks, fallbacks, overlapping

    def summary(self) -> str:
        """One line for people: what was baked, skipped and, in texture mode, how many prims
        fell back to per-point weights and how many have overlapping UVs."""
        where = f" → {self.output}" if self.output else ""
        if self.incremental is not None:
            where += (f" (incremental: {self.incremental['rebaked']} re-baked, "
                      f"{self.incremental['reused']} reused)")
        textures = ""
        counts = self.texture_counts()
        if counts is not None:
            textured, fallbacks, overlapping = counts
            textures = (f", textures for {textured} prim(s) ({fallbacks} fell back to per-point "
                        f"weights, {overlapping} with overlapping UVs)")
        return (f"baked {len(self.baked)} prim(s) with rule {self.rule} (rotation {self.rotation}), "
                f"{len(self.probes_used)} of {len(self.probes)} probe(s) used, "
                f"{len(self.skipped)} prim(s) skipped{textures} in "
                f"{self.timings.get('total', 0.0):.2f} s{where}")
