"""Files around a bake: open the input, build the output layer over it, save atomically.

The output layer sublayers the input by a path relative to itself and copies the input
root layer's stage metadata, so the baked stage reads as the input plus the bake. Saving
writes a temporary file beside the target and renames it over, so a failed bake leaves
no partial file and the input is never touched unless baking in place. A texture bake
commits its texture folder and its layer together (`commit`): the layer is the one switch.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import secrets
import shutil
import stat
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from pxr import Sdf, Tf, Usd

from ..errors import InputError, UsageError
from ..runtime import cleanup
from .protected import InputFiles, input_files, refuse_used, refuse_used_inside

# Root-layer metadata that shapes how the stage reads (SPEC §5). timeCodesPerSecond must
# match, or USD would rescale the sublayer's time samples.
STAGE_METADATA = ("defaultPrim", "upAxis", "metersPerUnit", "kilogramsPerUnit",
                  "startTimeCode", "endTimeCode", "startFrame", "endFrame",
                  "timeCodesPerSecond", "framesPerSecond")

_WRITABLE = (".usda", ".usdc", ".usd")


def open_layer(path: str, anonymous: bool = False) -> Sdf.Layer:
    """The layer at ``path``, or an InputError that names the file and what went wrong.

    ``anonymous``: a private copy read from disk now, even when a layer of that path is
    already open (and perhaps stale) in this process.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{path}: no such file")
    if p.is_dir():
        raise InputError(f"{path}: is a folder, not a USD file")
    if not p.is_file():  # USD would block on a FIFO (or read a device) forever
        raise InputError(f"{path}: is {_file_kind(p)}, not a regular file; give a USD file")
    if not Sdf.FileFormat.FindByExtension(p.suffix.lstrip(".") or "-"):
        raise InputError(f"{path}: not a USD file (expected .usda, .usdc, .usd or .usdz)")
    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(p)) if anonymous else Sdf.Layer.FindOrOpen(str(p))
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: cannot be read as USD: {_first_line(exc)}") from None
    if layer is None:
        raise InputError(f"{path}: cannot be read as USD")
    return layer


def _file_kind(path: Path) -> str:
    mode = path.stat().st_mode
    for test, kind in ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def _first_line(exc: Exception) -> str:
    """The human part of a Tf error ("Error in 'f' at line n in file x : 'message'")."""
    text = " ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip())
    match = re.search(r" : '(.*)'\s*$", text, re.DOTALL)
    message = match.group(1) if match else text
    return message.removeprefix("Error: ").strip() or type(exc).__name__


def open_stage(layer: Sdf.Layer, only: Sequence[str] | None = None) -> Usd.Stage:
    """A stage on ``layer`` with every payload loaded; with ``only``, masked to those prims
    (their ancestors and descendants) and, recursively, what their relationships target (a
    PointInstancer's prototypes, a skinned mesh's skeleton and animation): a tile job's."""
    from pxr import UsdUtils

    # USD's own multi-line warnings while composing (a reference that does not resolve)
    # are held: the bake reports each composition error as a skipped prim, in one line.
    held = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        if only is not None:
            stage = Usd.Stage.OpenMasked(layer, Usd.StagePopulationMask(list(only)), Usd.Stage.LoadAll)
            stage.ExpandPopulationMask()
            return stage
        return Usd.Stage.Open(layer, Usd.Stage.LoadAll)
    except Tf.ErrorException as exc:
        raise InputError(f"{layer.identifier}: cannot open the stage: {_first_line(exc)}") from None
    finally:
        held.TakeUncoalescedDiagnostics()
        del held


def check_output_path(output: str, input_path: str, in_place: bool = True) -> None:
    """Reject outputs the bake cannot write, before any work is done (``in_place``: the
    command has --in-place to suggest when the output is the input)."""
    out = Path(output)
    if out.suffix not in _WRITABLE:
        raise UsageError(f"output {output}: extension must be one of {', '.join(_WRITABLE)}")
    control = _control_character(output)
    if control:
        raise UsageError(f"output {output!r}: the name holds the control character {control}, "
                         "which USD asset paths cannot hold; choose another name")
    control = _control_character(os.path.realpath(input_path))
    if control:
        raise UsageError(f"input {input_path!r}: the path holds the control character {control}, "
                         "which USD asset paths cannot hold, so no output layer can sublayer it; "
                         "rename the file" + (" or bake it --in-place" if in_place else ""))
    if out.resolve() == Path(input_path).resolve() or _same_file(out, Path(input_path)):
        hint = ("use --in-place to bake into the input" if in_place
                else "write it to a new file; the input is never modified")
        raise UsageError(f"output {output} is the input; {hint}")
    if os.sep != "\\" and "\\" in str(out.resolve()):
        raise UsageError(f"output {output}: its path holds a backslash, which USD reads as a "
                         "folder separator when it resolves the output's relative paths (its "
                         "sublayer of the input would not be found); choose a path without '\\'")
    if not out.resolve().parent.is_dir():
        raise InputError(f"output {output}: folder {out.resolve().parent} does not exist")


def _control_character(text: str) -> str | None:
    """The first control character of ``text``, as U+XXXX, or None."""
    found = next((c for c in text if ord(c) < 32 or 127 <= ord(c) < 160), None)
    return None if found is None else f"U+{ord(found):04X}"


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_writes(layer: Sdf.Layer, name: str, output: str | None, *,
                 files: Sequence[tuple[str, str]] = (),
                 folders: Sequence[tuple[os.PathLike[str], str]] = ()) -> InputFiles:
    """Refuse (UsageError, before any work) to write over anything the input ``layer``
    (given as ``name``) composes or uses, resolved as USD resolves it
    (`usdprobe.sink.protected`): the output layer (None: in place, into the input's own
    file), the texture folder a save prunes beside it, and the ``files`` (path, role) and
    ``folders`` (path, role) the command writes too. Returns the input's files, whose
    layers stay open while the caller holds them (the stage composes them next)."""
    from . import texture_file

    used = input_files(layer, name)
    spared: set[Path] = set()
    if output is not None:
        refuse_used(used, output, f"output {output}")
        target = Path(output).resolve()
    else:  # in place: the layer's own weights textures are what the bake replaces
        target = Path(layer.realPath).resolve()
        spared = _texture_assets(layer, target)
    refuse_used_inside(used, texture_file.texture_folder(target),
                       f"output {output or name}: its texture folder", spared)
    for path, role in files:
        refuse_used(used, path, role)
    for folder, role in folders:
        refuse_used_inside(used, folder, role)
    return used


def check_in_place(layer: Sdf.Layer, name: str) -> None:
    """Refuse (UsageError, before any work) an in-place bake of a file it may not or cannot
    rewrite faithfully: a read-only one, or one with other hard links (an atomic rename
    gives the name a new inode; writing through the old one would let a reader see a
    half-written file)."""
    path = in_place_path(layer)
    st = path.stat()
    mode = stat.S_IMODE(st.st_mode)
    if not os.access(path, os.W_OK) or not mode & 0o222:
        raise UsageError(f"input {name} is read-only (mode {mode:04o}), so --in-place may not "
                         "rewrite it; make it writable (chmod u+w) or bake to a new layer with -o")
    if st.st_nlink > 1:
        raise UsageError(f"input {name} has {st.st_nlink} hard links: --in-place replaces the "
                         "file atomically, which would leave the other names with the old "
                         "content (and writing through the shared inode is not atomic); bake "
                         "to a new layer with -o, or give the file its own copy first")


def output_layer(input_layer: Sdf.Layer, output: str) -> Sdf.Layer:
    """An anonymous layer over the input, with the input's stage metadata, for baking into."""
    layer = Sdf.Layer.CreateAnonymous(Path(output).name)
    src, dst = input_layer.pseudoRoot, layer.pseudoRoot
    for key in STAGE_METADATA:
        if src.HasInfo(key):
            dst.SetInfo(key, src.GetInfo(key))
    layer.subLayerPaths.append(input_layer.realPath or input_layer.identifier)
    return layer


def write_layer_data(layer: Sdf.Layer, entries: Mapping[str, object]) -> None:
    """Set ``entries`` in ``layer``'s customLayerData (the bake's record of its options and
    fingerprints), keeping the others. customLayerData is set whole: one set for all."""
    data = dict(layer.customLayerData)
    data.update(entries)
    layer.customLayerData = data


def save_output(layer: Sdf.Layer, input_layer: Sdf.Layer, output: str,
                staging: Path | None = None) -> Path | None:
    """Point the sublayer at the input relative to ``output`` and write it atomically
    (with the texture folder ``staging``, see `commit`, which names what it returns)."""
    out = Path(output).resolve()
    source = input_layer.realPath or input_layer.identifier
    relative = os.path.relpath(source, out.parent)
    if not relative.startswith(".."):
        relative = "./" + relative
    layer.subLayerPaths[0] = relative.replace(os.sep, "/")
    return commit(layer, out, staging=staging)


def in_place_path(layer: Sdf.Layer) -> Path:
    """The file an in-place bake rewrites: the input's own file, through any symbolic link
    (the link stays a link)."""
    path = Path(layer.realPath).resolve()
    if path.suffix not in _WRITABLE:
        raise UsageError(f"{layer.realPath}: {path.suffix} files cannot be baked in place; "
                         "bake to a new layer with -o")
    return path


def save_in_place(layer: Sdf.Layer, staging: Path | None = None) -> Path | None:
    """Write the (edited) input layer back over its file atomically."""
    path = in_place_path(layer)
    args = {}
    if path.suffix == ".usd":  # keep what the .usd file holds: text stays text, crate stays crate
        args["format"] = "usda" if Sdf.FileFormat.FindById("usda").CanRead(str(path)) else "usdc"
    return commit(layer, path, args, staging)


def new_staging_folder(layer_file: str | os.PathLike[str]) -> Path:
    """A fresh folder for the textures of one bake of ``layer_file``; removed unless committed."""
    from . import texture_file

    parent = texture_file.texture_folder(layer_file)
    staging = parent / texture_file.staging_name()
    if not parent.is_dir():
        cleanup.remove_unless_finished(parent)
    cleanup.remove_unless_finished(staging)
    try:
        staging.mkdir(parents=True)
    except OSError as exc:
        cleanup.discard()
        raise InputError(f"{parent}: cannot create the texture folder: {exc.strerror}") from None
    return staging


def commit(layer: Sdf.Layer, path: Path, args: dict[str, str] | None = None,
           staging: Path | None = None) -> Path | None:
    """Write ``layer`` over ``path`` atomically, with its textures when ``staging`` holds them;
    returns the texture folder ``staging`` became.

    The texture folder gets its final name (a digest of its files, so a re-bake that writes
    the same textures gives the same layer) and the layer's asset paths follow it; the layer
    is written beside ``path`` and renamed over it, the one moment the new output appears.
    Then whatever in the texture folder nothing points at (an earlier bake's textures) is
    removed. Signals are held during the switch, and bakes of the same folder take turns.
    """
    from . import texture_file  # OpenImageIO loads only where textures are

    cleanup.begin()
    final, renamed = None, False
    if staging is not None:
        final = staging.with_name(texture_file.folder_digest(staging))
        _repoint_textures(layer, staging.name, final.name)
    tmp = path.with_name(f".usdprobe-{os.getpid()}-{secrets.token_hex(3)}.tmp{path.suffix}")
    cleanup.remove_unless_finished(tmp)
    try:
        try:
            if not layer.Export(str(tmp), comment="", args=args or {}):
                raise InputError(f"{path}: could not be written")
        except Tf.ErrorException as exc:
            raise InputError(f"{path}: could not be written: {_write_error(exc, tmp)}") from None
        _keep_mode(path, tmp)
        with _turn(path.parent), cleanup.signals_held():
            if staging is not None and final is not None and not final.is_dir():
                # (else: the same textures are in place already)
                os.rename(staging, final)
                renamed = True
            try:
                os.replace(tmp, path)
            except OSError:
                if renamed and final is not None:
                    cleanup.remove_unless_finished(final)
                raise
            cleanup.mark_committed()
            with contextlib.suppress(OSError):  # tidying: the output is in place already
                if staging is not None and not renamed:  # its twin was there already
                    shutil.rmtree(staging, ignore_errors=True)
                folder = texture_file.texture_folder(path)
                if folder.is_dir():
                    texture_file.remove_unreferenced(folder, _texture_assets(layer, path))
    except OSError as exc:
        raise InputError(f"{path}: could not be written: {exc.strerror}") from None
    finally:
        if not cleanup.committed():
            cleanup.discard()
    return final


def _keep_mode(path: Path, tmp: Path) -> None:
    """Give ``tmp`` the permissions (and, where allowed, the owner and group) of the file
    ``path`` it replaces, so that the rename changes the content only."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return
    os.chmod(tmp, stat.S_IMODE(st.st_mode))
    with contextlib.suppress(OSError):  # only root may give a file away
        os.chown(tmp, st.st_uid, st.st_gid)


def _texture_prims(layer: Sdf.Layer) -> Iterator[Sdf.AttributeSpec]:
    """The weights-texture attribute specs of ``layer`` (file 0 and any further files)."""
    from ..tokens import WEIGHTS_TEXTURE

    stack = list(layer.rootPrims)
    while stack:
        spec = stack.pop()
        stack.extend(spec.nameChildren)
        for attr in spec.attributes:
            if attr.name.startswith(WEIGHTS_TEXTURE):
                yield attr


def texture_assets(layer: Sdf.Layer) -> dict[str, list[str]]:
    """The weights-texture asset paths of each prim spec of ``layer`` (file 0 first), as the
    layer holds them: after `commit`, the committed folder's."""
    from ..tokens import WEIGHTS_TEXTURE

    found: dict[str, dict[int, str]] = {}
    for attr in _texture_prims(layer):
        value = attr.default
        if isinstance(value, Sdf.AssetPath) and value.path:
            index = int(attr.name.removeprefix(WEIGHTS_TEXTURE) or 0)
            found.setdefault(str(attr.path.GetPrimPath()), {})[index] = value.path
    return {path: [files[i] for i in sorted(files)] for path, files in found.items()}


def _repoint_textures(layer: Sdf.Layer, old: str, new: str) -> None:
    """Asset paths into the texture folder named ``old`` now name ``new``."""
    for attr in _texture_prims(layer):
        value = attr.default
        if isinstance(value, Sdf.AssetPath) and f"/{old}/" in value.path:
            attr.default = Sdf.AssetPath(value.path.replace(f"/{old}/", f"/{new}/", 1))


def _texture_assets(layer: Sdf.Layer, path: Path) -> set[Path]:
    """The files the layer written at ``path`` points at through its weights textures."""
    found = set()
    for attr in _texture_prims(layer):
        value = attr.default
        if isinstance(value, Sdf.AssetPath) and value.path:
            found.add(Path(os.path.normpath(path.parent / value.path)))
    return found


def _write_error(exc: Exception, tmp: Path) -> str:
    """USD's first message for a failed write (a full disk repeats one per buffer), without
    its C++ function and source-file names, naming the output rather than the temporary."""
    text = str(exc)
    messages = re.findall(r"Error in '[^']*' at line \d+ in file \S+ : '(.*?)'(?=\s*(?:Error in '|\Z))",
                          text, re.DOTALL)
    message = (messages[0] if messages else _first_line(exc)).strip()
    message = re.sub(r"\b[\w:]*::[\w:~]+(\(\))?:?\s*", "", message)  # e.g. SdfLayer::Export
    return message.replace(str(tmp), "the file").strip() or "the write failed"


@contextlib.contextmanager
def _turn(folder: Path) -> Iterator[None]:
    """One committing bake at a time in ``folder`` (an advisory lock on the folder itself)."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def usdc_bytes(layer: Sdf.Layer) -> bytes:
    """``layer`` as the bytes of a usdc file (a helper's shard layer, sent to the bake)."""
    import tempfile

    handle, path = tempfile.mkstemp(suffix=".usdc", prefix="usdprobe-shard-")
    os.close(handle)
    try:
        if not layer.Export(path):
            raise OSError(f"could not write a shard layer to {path}")
        with open(path, "rb") as file:
            return file.read()
    finally:
        os.unlink(path)


@contextlib.contextmanager
def usdc_layer(data: bytes) -> Iterator[Sdf.Layer]:
    """The layer of usdc ``data`` (`usdc_bytes`), for the time of the ``with`` block."""
    import tempfile

    handle, path = tempfile.mkstemp(suffix=".usdc", prefix="usdprobe-shard-")
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(data)
        layer = Sdf.Layer.OpenAsAnonymous(path)
        if layer is None:
            raise OSError(f"could not read a shard layer back from {path}")
        yield layer
        del layer
    finally:
        os.unlink(path)
