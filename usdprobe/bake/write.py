"""Stage 3 of a bake: write weighed items into the stage's edit target and list them in the
plan's report; `finish` closes the report (prototype problems, fingerprints, timings).

A helper process can write its shard itself (`write_shard`: into a layer of its own, sent
back as usdc bytes with what the report needs); the bake then only copies the specs over
(`merge_shard`), so authoring, the dearest part of writing, runs in parallel too."""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass

from pxr import Sdf, Usd

from ..core.texels import OVERLAP_WARNING_SHARE
from ..sink.binding import BindingWriter, block_bindings
from ..sink.carry import copy_binding
from ..sink.layers import usdc_bytes, usdc_layer
from ..source.composition import bound_in_layer, composers
from ..source.instances import prototype_problems
from .fingerprints import Fingerprints, ItemPrint, item_print, options_digest, probe_prints
from .plan import BakePlan
from .report import BakedPrim, BakeReport, Note
from .weigh import Outcome, PerPointFallback, TextureFiles


def write(plan: BakePlan, results: Sequence[Outcome]) -> None:
    """Author a batch of results in one ChangeBlock and list them in the plan's report."""
    report = plan.report
    t0 = _time.perf_counter()
    with Sdf.ChangeBlock():
        for result in results:
            if isinstance(result, Note):
                report.skipped.append(result)
                continue
            if result.fingerprint is not None:
                plan.prints[result.binding.path] = result.fingerprint
            binding = result.binding
            written = plan.bindings.write(plan.stage, binding)
            if plan.fingerprints:  # what an incremental bake checks before it reuses it
                plan.binding_digests[binding.path] = written.digest()
            if isinstance(result.texture, PerPointFallback):
                report.notes.append(f"{binding.path}: texture mode: {result.texture.reason}; "
                                    "per-point weights instead")
            elif isinstance(result.texture, TextureFiles) and \
                    result.texture.overlap_share > OVERLAP_WARNING_SHARE:
                report.warnings.append(Note(binding.path, overlap_warning(result.texture.found)))
            report.baked.append(BakedPrim(binding.path, result.kind,
                                          max(len(v[2]) for v in binding.values), binding.probes,
                                          written.interpolation,
                                          None if result.texture is None else result.texture.entry()))
    report.timings["write"] += _time.perf_counter() - t0


@dataclass(frozen=True, slots=True)
class WrittenShard:
    """A shard a helper wrote into a layer of its own (`write_shard`): the layer as usdc
    bytes, and what the bake's report and fingerprints take from it."""

    data: bytes
    baked: tuple[BakedPrim, ...]
    skipped: tuple[Note, ...]
    notes: tuple[str, ...]
    warnings: tuple[Note, ...]
    prints: dict[str, ItemPrint]
    digests: dict[str, str]


def writes_apart(stage: Usd.Stage) -> bool:
    """Whether helpers may write their shards apart for the bake to copy: the edit target is
    an anonymous layer (the bake's own output layer, or a session layer) at the stage's own
    paths. (An input baked in place holds the prims' own specs, which a copied prim spec
    would replace.)"""
    target = stage.GetEditTarget()
    return target.GetLayer().anonymous and target.GetMapFunction().isIdentityPathMapping


def write_shard(plan: BakePlan, results: Sequence[Outcome]) -> WrittenShard:
    """Author ``results`` as `write` does, but into a layer of this process's own (a helper's),
    and return it with the report's entries for them."""
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    report = BakeReport(plan.report.rule, plan.report.rotation, plan.report.time)
    report.timings["write"] = 0.0
    own = dataclasses.replace(plan, report=report, bindings=BindingWriter(layer), prints={},
                              binding_digests={})
    write(own, results)
    return WrittenShard(usdc_bytes(layer), tuple(report.baked), tuple(report.skipped), tuple(report.notes),
                        tuple(report.warnings), own.prints, own.binding_digests)


def merge_shard(plan: BakePlan, shard: WrittenShard) -> None:
    """Copy a helper's shard into the stage's edit target (each prim's binding specs, in one
    ChangeBlock) and list its items in the plan's report, as `write` would have."""
    report = plan.report
    t0 = _time.perf_counter()
    target = plan.stage.GetEditTarget()
    layer = target.GetLayer()
    with usdc_layer(shard.data) as source, Sdf.ChangeBlock():
        for baked in shard.baked:
            spec = Sdf.Path(baked.path)
            copy_binding(source, spec, layer, target.MapToSpecPath(spec))
    report.baked.extend(shard.baked)
    report.skipped.extend(shard.skipped)
    report.notes.extend(shard.notes)
    report.warnings.extend(shard.warnings)
    plan.prints.update(shard.prints)
    plan.binding_digests.update(shard.digests)
    report.timings["write"] += _time.perf_counter() - t0


def block_composers(stage: Usd.Stage) -> list[str]:
    """Block the binding on every prim that composes a bound prim's opinions without being
    bound itself (SPEC §2: an internal reference, inherit or specialize in the root layer
    stack carries the edit target's opinions on one prim to another); the report's notes.
    The bound prims are those the edit target's layer binds (this bake's, and bindings
    carried over by an incremental or live bake)."""
    target = stage.GetEditTarget()
    if not target.GetMapFunction().isIdentityPathMapping:  # bakes write the root or session layer
        return []
    found = composers(stage, bound_in_layer(target.GetLayer()))
    block_bindings(stage, [str(prim.GetPath()) for prim, _ in found])
    return [f"{prim.GetPath()}: composes the binding baked on {source} (an internal reference, "
            "inherit or specialize in the root layer stack): its binding is blocked there"
            for prim, source in found]


def overlap_warning(found: dict) -> str:
    """The report's warning for a texture whose UVs overlap (its ``texture`` entry ``found``)."""
    return (f"texture mode: UV set '{found['uv']}' overlaps: {found['overlappingTexels']:,} of "
            f"its {found['texels']:,} covered texels ({found['overlappingShare']:.1%}, above "
            f"{OVERLAP_WARNING_SHARE:.0%}) lie under more than one UV triangle, and each holds the "
            "weights of one of those surface points only (the later triangle's): give the prim "
            "UVs that do not overlap, or bake it in vertex mode (validate: RP020)")


def finish(plan: BakePlan, extra_problems: Sequence[tuple[str, str]] = ()) -> BakeReport:
    """The plan's report, complete: prototype problems met (here and in ``extra_problems``,
    a worker's), the fingerprints when the plan gathers them, the total time."""
    report = plan.report
    t0 = _time.perf_counter()
    report.notes.extend(block_composers(plan.stage))
    report.timings["write"] += _time.perf_counter() - t0
    problems = dict.fromkeys([*extra_problems,
                              *prototype_problems([f.prototypes for f in plan.frames])])
    report.skipped.extend(Note(path, reason) for path, reason in problems)
    if plan.fingerprints:
        skipped = {n.path: n.reason for n in report.skipped}
        for item in plan.items:  # an unreadable item's print is that of its reason
            if item.path not in plan.prints and item.path in skipped:
                plan.prints[item.path] = item_print(item, [skipped[item.path]] * len(plan.frames))
        prints = {path: dataclasses.replace(p, binding=plan.binding_digests.get(path, ""))
                  for path, p in plan.prints.items()}
        report.fingerprints = Fingerprints(options_digest(plan.options), prints,
                                           probe_prints(plan.frames, plan.rule))
    report.timings["total"] = _time.perf_counter() - plan.started
    return report
