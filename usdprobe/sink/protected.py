"""The files a write must never replace: everything its input composes or uses.

They are resolved as USD resolves them, layer by layer from the input's root (what
`UsdUtils.ComputeAllDependencies` finds): every sublayer, reference, payload (loaded or not),
variant and value clip, each asset path (cubemaps, textures, UDIM tiles), and the paths that
do not resolve yet (writing one would make the input compose the output).
They are compared by real path (through symbolic links) and by inode (hard links), so no
spelling of a path lets a bake overwrite what its input reads.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable
from dataclasses import dataclass

from pxr import Ar, Sdf, Tf, UsdUtils

from ..errors import UsageError

# How the input depends on a file, as the messages say it.
USES = {"layer": "composes", "asset": "uses", "unresolved": "names but cannot find yet"}


@dataclass(frozen=True, slots=True)
class InputFiles:
    """The files an input layer depends on: real path -> how (`USES`). ``layers`` keeps the
    layers the dependency walk opened alive, so the stage composed next does not read them
    again."""

    name: str  # the input as given, for messages
    files: dict[str, str]
    inodes: dict[tuple[int, int], str]  # (device, inode) -> real path
    layers: tuple[Sdf.Layer, ...]

    def what(self, path: str | os.PathLike[str]) -> tuple[str, str] | None:
        """(real path, what it is) when ``path`` names one of the files, else None."""
        real = os.path.realpath(path)
        if real in self.files:
            return real, self.files[real]
        key = _inode(real)
        if key is not None and key in self.inodes:
            return self.inodes[key], self.files[self.inodes[key]]
        return None

    def inside(self, folder: str | os.PathLike[str],
               except_: Iterable[str | os.PathLike[str]] = ()) -> str | None:
        """A file (real path) under ``folder``, other than ``except_``, or None."""
        root = os.path.realpath(folder) + os.sep
        spared = {os.path.realpath(p) for p in except_}
        return next((f for f in sorted(self.files)
                     if f.startswith(root) and f not in spared), None)


def input_files(layer: Sdf.Layer, name: str | None = None) -> InputFiles:
    """Every file ``layer`` (an input, open) composes or uses (module docstring)."""
    resolver = Ar.GetResolver()
    files: dict[str, str] = {}
    layers = [layer]
    seen = {layer.identifier, layer.realPath}
    with Ar.ResolverContextBinder(resolver.CreateDefaultContextForAsset(layer.identifier)):
        for current in layers:  # grows as layers are found
            if current.realPath:
                files[os.path.realpath(_file_of(current.realPath))] = "layer"
            for resolved, authored in _asset_paths(current, resolver):
                if not resolved:
                    files.setdefault(os.path.realpath(_file_of(authored)), "unresolved")
                    continue
                if resolved in seen:
                    continue
                seen.add(resolved)
                found = _layer_of(resolved)
                if found is None:
                    files.setdefault(os.path.realpath(_file_of(resolved)), "asset")
                elif found.identifier == resolved or found.identifier not in seen:
                    seen.add(found.identifier)
                    layers.append(found)
    inodes = {key: path for path in files if (key := _inode(path)) is not None}
    return InputFiles(name or layer.identifier, files, inodes, tuple(layers))


def _asset_paths(layer: Sdf.Layer, resolver: Ar.Resolver) -> list[tuple[str, str]]:
    """(resolved path or "", anchored path) of every asset path ``layer`` authors: its
    sublayers, references, payloads, clips and asset values, in every variant.
    `UsdUtils.ModifyAssetPaths` visits them (a path returned unchanged changes nothing);
    unlike `UsdUtils.ComputeAllDependencies` it does not warn about paths that do not
    resolve, which are data here (the bake and validation report them their own way)."""
    authored: list[str] = []

    def visit(path: str) -> str:
        authored.append(path)
        return path

    UsdUtils.ModifyAssetPaths(layer, visit)
    found: list[tuple[str, str]] = []
    for path in dict.fromkeys(authored):
        if not path:
            continue
        anchored = layer.ComputeAbsolutePath(path)
        if "<UDIM>" in anchored:  # every tile on disk
            pattern = anchored.replace("<UDIM>", "[1-9][0-9][0-9][0-9]")
            found.extend((tile, tile) for tile in sorted(glob.glob(glob.escape(
                os.path.dirname(pattern)) + os.sep + os.path.basename(pattern))))
            continue
        found.append((str(resolver.Resolve(anchored)), anchored))
    return found


def _layer_of(resolved: str) -> Sdf.Layer | None:
    """The layer at ``resolved`` when it is one USD reads (else None: a plain asset)."""
    suffix = os.path.splitext(_file_of(resolved))[1].lstrip(".")
    if not suffix or not Sdf.FileFormat.FindByExtension(suffix) or not os.path.isfile(
            _file_of(resolved)):
        return None
    try:
        return Sdf.Layer.FindOrOpen(resolved)
    except Tf.ErrorException:  # unreadable: still a file the input names
        return None


def refuse_used(used: InputFiles, path: str | os.PathLike[str], role: str) -> None:
    """UsageError when ``path`` (what the command writes as ``role``, e.g. ``output x.usda``)
    is one of the input's files."""
    found = used.what(path)
    if found is not None:
        real, kind = found
        raise UsageError(f"{role} is a file {used.name} {USES[kind]} ({real}): writing it would "
                         "change what the input reads; write to another file")


def refuse_used_inside(used: InputFiles, folder: str | os.PathLike[str], role: str,
                       except_: Iterable[str | os.PathLike[str]] = ()) -> None:
    """UsageError when ``folder`` (one the command replaces or prunes, described by ``role``)
    holds one of the input's files."""
    found = used.inside(folder, except_)
    if found is not None:
        raise UsageError(f"{role} {folder} holds {found}, a file {used.name} "
                         f"{USES[used.files[found]]}, and a bake removes what it did not write "
                         "there; choose another output name, or move that file")


def _file_of(path: str) -> str:
    """The file of a resolved path: a package's own for a path inside it (``a.usdz[b.png]``)."""
    return path.split("[", 1)[0] if path.endswith("]") and "[" in path else path


def _inode(path: str) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino
