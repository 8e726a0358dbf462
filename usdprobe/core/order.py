"""How a rule orders probes by their keys (SPEC §4 and §9): each key ascending or descending,
compared exactly or within URP's relative tie, then by path.

URP documents a relative tie of 1e-6 on volumes, areas and |diagonal|² (`same_size`); the
SPEC §9 engines compare their float32 keys exactly (HDRP the bits of 8·e₀e₁e₂, Godot
``-length(extents)``, EEVEE ``volume != volume``), so only bitwise-equal keys fall through to
the next one. A `KeyOrder` says which, key by key; `KeyOrder.sort` is the one sort with that
comparison (the bake's stage order, incremental's re-orderings and RP010 all use it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

RELATIVE_TIE = 1e-6  # SPEC §4: volumes, areas and |diagonal|² this close count as equal

T = TypeVar("T")
Keys = tuple[float, ...]


def same_size(a: float, b: float) -> bool:
    """Whether two volumes, areas or squared diagonals tie (relative 1e-6)."""
    return abs(a - b) <= RELATIVE_TIE * max(abs(a), abs(b))


def tie_groups(values: Sequence[float]) -> list[int]:
    """A group number per value of ``values`` (given in rank order): a group starts at the
    first value that is not within the relative tie of the group's first member.

    Pairwise "within 1e-6" is not transitive (a ~ b and b ~ c without a ~ c); anchoring each
    group on its first member makes "same group" an equivalence, so the order built on it
    is total and transitive, and independent of the order candidates arrive in.
    """
    groups: list[int] = []
    first = None
    for v in values:
        if first is None or not same_size(first, v):
            first = v
            groups.append(len(groups) and groups[-1] + 1)
        else:
            groups.append(groups[-1])
    return groups


def runs(items: Sequence[T], value: Callable[[T], float], tolerant: bool) -> list[list[T]]:
    """``items`` (in rank order of ``value``) cut into runs of equal values: `tie_groups`
    when ``tolerant``, bitwise equality otherwise."""
    out: list[list[T]] = []
    if tolerant:
        for item, group in zip(items, tie_groups([value(i) for i in items]), strict=True):
            if group == len(out):
                out.append([])
            out[-1].append(item)
        return out
    for item in items:
        if out and value(out[-1][0]) == value(item):
            out[-1].append(item)
        else:
            out.append([item])
    return out


@dataclass(frozen=True, slots=True)
class KeyOrder:
    """The keys a rule orders probes by, before the path: their names (for explanations),
    whether each sorts high first, and whether each ties within `RELATIVE_TIE` (URP's
    documented tie) or only when bitwise equal (the engines' float compares)."""

    names: tuple[str, ...]
    descending: tuple[bool, ...]
    tolerant: tuple[bool, ...]
    text: str  # the keys in words, for RP010: "importance, volume and shape"

    def equal(self, level: int, a: float, b: float) -> bool:
        """Whether key ``level`` of two probes ties."""
        return same_size(a, b) if self.tolerant[level] else a == b

    def ties(self, a: Keys, b: Keys) -> bool:
        """Whether two probes tie on every key (only their paths order them)."""
        return all(self.equal(i, x, y) for i, (x, y) in enumerate(zip(a, b, strict=True)))

    def first_difference(self, a: Keys, b: Keys) -> int | None:
        """The first key on which ``a`` and ``b`` do not tie, or None."""
        return next((i for i, (x, y) in enumerate(zip(a, b, strict=True))
                     if not self.equal(i, x, y)), None)

    def sort(self, items: Sequence[T], keys: Callable[[T], Keys], path: Callable[[T], str]) -> list[T]:
        """``items`` by each key in turn, ties (as `equal` says) by the next, then by ``path``.
        Transitive: the order does not depend on the order the items come in."""
        depth = len(self.names)

        def order(group: list[T], level: int) -> list[T]:
            if level == depth or len(group) < 2:
                return sorted(group, key=path)
            sign = -1.0 if self.descending[level] else 1.0
            ranked = sorted(group, key=lambda i: sign * keys(i)[level])
            return [i for run in runs(ranked, lambda i: keys(i)[level], self.tolerant[level])
                    for i in order(run, level + 1)]

        return order(list(items), 0)
