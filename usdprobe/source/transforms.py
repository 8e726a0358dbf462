"""Transforms as the bake reads them: USD's XformCache, with its failures made reasons.

An xformOp USD cannot evaluate (an unknown op type, a value of the wrong type, an op the
order names but nobody authored) makes `UsdGeom.XformCache` raise a multi-line
`Tf.ErrorException` once — and then cache the identity it fell back to, so that every
later prim under the same parent is silently placed wrong. A NaN in a translate gives a
NaN matrix without a word. `CheckedXformCache` answers the same questions but raises
`UnreadablePrimError` with one line naming the prim whose xformOps are at fault, for the
prim asked about and for every prim under it, whichever was asked first.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom

from ..errors import UnreadablePrimError


class CheckedXformCache(UsdGeom.XformCache):
    """`UsdGeom.XformCache` whose answers are usable or an `UnreadablePrimError`: the
    prim's and its ancestors' xformOps evaluate, and the matrix is finite."""

    def __init__(self, time: Usd.TimeCode) -> None:
        super().__init__(time)
        self._time = time
        self._bad: dict[Sdf.Path, str] = {}  # prims whose own xformOps fail → why

    def GetLocalToWorldTransform(self, prim: Usd.Prim) -> Gf.Matrix4d:
        self._check_known(prim)
        try:
            matrix = super().GetLocalToWorldTransform(prim)
        except Tf.ErrorException as exc:
            raise self._located(prim, exc) from None
        if not _finite(matrix):
            raise UnreadablePrimError(self._not_finite(prim, None))
        return matrix

    def ComputeRelativeTransform(self, prim: Usd.Prim, ancestor: Usd.Prim) -> tuple[Gf.Matrix4d, bool]:
        self._check_known(prim, ancestor)
        try:
            matrix, resets = super().ComputeRelativeTransform(prim, ancestor)
        except Tf.ErrorException as exc:
            raise self._located(prim, exc, ancestor) from None
        if not _finite(matrix):
            raise UnreadablePrimError(self._not_finite(prim, ancestor))
        return matrix, resets

    def _check_known(self, prim: Usd.Prim, stop: Usd.Prim | None = None) -> None:
        """The reason of a prim in ``prim``'s transform chain already found at fault."""
        if not self._bad:
            return
        path = prim.GetPath()
        if not any(path.HasPrefix(bad) for bad in self._bad):  # (then the exact chain)
            return
        for p in _chain(prim, stop):
            why = self._bad.get(p.GetPath())
            if why is not None:
                raise UnreadablePrimError(_blame(p, why))

    def _located(self, prim: Usd.Prim, exc: Tf.ErrorException,
                 stop: Usd.Prim | None = None) -> UnreadablePrimError:
        """Which prims of the chain fail on their own (each remembered), as one reason."""
        culprit = None
        for p in _chain(prim, stop):
            why = self._own_problem(p)
            if why is not None:
                self._bad[p.GetPath()] = why
                culprit = (p, why)
        if culprit is None:  # not one op on its own: USD's words, on one line
            return UnreadablePrimError(f"its transform cannot be computed ({usd_message(exc)})")
        return UnreadablePrimError(_blame(*culprit))

    def _own_problem(self, prim: Usd.Prim) -> str | None:
        xformable = UsdGeom.Xformable(prim)
        try:
            xformable.GetLocalTransformation(self._time)
        except Tf.ErrorException as exc:
            order = xformable.GetXformOpOrderAttr().Get() or []
            return f"{usd_message(exc)} (xformOpOrder {list(order)})"
        return None

    def _not_finite(self, prim: Usd.Prim, stop: Usd.Prim | None) -> str:
        """The reason for a matrix with inf or NaN: the first prim from the top whose own
        xformOps give a non-finite local transform."""
        for p in reversed(list(_chain(prim, stop))):
            local = UsdGeom.Xformable(p).GetLocalTransformation(self._time)
            if not _finite(local):
                return (f"its transform is not finite at the bake time (the xformOps of "
                        f"{p.GetPath()} hold inf or NaN); a translate, rotate, scale or matrix "
                        "must be finite")
        return ("its transform is not finite at the bake time (the product of finite xformOps "
                "overflows)")


def _chain(prim: Usd.Prim, stop: Usd.Prim | None = None) -> Iterator[Usd.Prim]:
    """``prim`` and the Xformable ancestors its world (or ``stop``-relative) transform
    depends on: up to ``stop``, or to a prim that resets the transform stack."""
    while prim and not prim.IsPseudoRoot() and prim != stop:
        xformable = UsdGeom.Xformable(prim)
        if xformable:
            yield prim
            if xformable.GetResetXformStack():
                return
        prim = prim.GetParent()


def _blame(culprit: Usd.Prim, why: str) -> str:
    # The culprit by path even when it is the prim asked about: the reason may be reported
    # for another prim (a skeleton's, for the mesh it poses).
    return f"the xformOps of {culprit.GetPath()} cannot be evaluated: {why}"


def _finite(matrix: Gf.Matrix4d) -> bool:
    return bool(np.isfinite(np.array(matrix)).all())


def one_line(text: str) -> str:
    """A USD diagnostic's text on one line, as a clause (no final full stop)."""
    text = " ".join(text.split()).rstrip(".")
    return text[:1].lower() + text[1:]


def usd_message(exc: BaseException) -> str:
    """The human part of a Tf error or warning (USD's "Error in 'f' at line n in file x :
    'message'" lines), as one line: the first message, without USD's fallback note."""
    for line in str(exc).splitlines():
        match = re.search(r" : '(.*)'\s*$", line)
        if match:
            text = match.group(1)
            break
    else:
        text = " ".join(str(exc).split()) or type(exc).__name__
    text = text.replace(" Returning identity matrix.", "").rstrip(".")
    return text[:1].lower() + text[1:]
