"""Weights folders (``config.json`` + ``model.safetensors``, and a training run's ``train_state.pt``),
written as one unit and read with the same checks for every kind of model openmoo ships: the
detector (miniowl) and the policies.

A save is a small journal, so a kill at any instant leaves either the previous checkpoint or the new
one, complete, never a mix of files from two steps:

1. every file is written beside its final name as ``NAME.next`` and flushed to disk;
2. ``checkpoint.commit`` (the list of names) is written atomically: from here on the new checkpoint
   is the folder's checkpoint;
3. each ``NAME.next`` replaces ``NAME``; the commit marker is removed.

A reader that finds a commit marker reads the ``.next`` files that are still there (the save was
committed but not finished); ``.next`` files without a marker belong to a save that never committed
and are ignored. The next writer (or ``finish``) completes or discards them.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path

CONFIG, WEIGHTS = "config.json", "model.safetensors"
COMMIT, NEXT = "checkpoint.commit", ".next"


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def finish(folder: str | Path) -> None:
    """Complete a committed save (kill between steps 2 and 3) or discard an uncommitted one."""
    folder = Path(folder)
    marker = folder / COMMIT
    if marker.exists():
        for name in json.loads(marker.read_text()):
            nxt = folder / (name + NEXT)
            if nxt.exists():
                os.replace(nxt, folder / name)
        marker.unlink()
    for stray in [*folder.glob("*" + NEXT), *folder.glob(COMMIT + ".tmp*")]:
        stray.unlink()


def write_folder(folder: str | Path, writers: dict[str, Callable[[Path], None]]) -> Path:
    """Write the files ``{name: write(path)}`` into ``folder`` as one unit (see the module doc)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    finish(folder)
    for name, write in writers.items():
        path = folder / (name + NEXT)
        write(path)
        _fsync(path)
    tmp = folder / f"{COMMIT}.tmp{os.getpid()}"
    tmp.write_text(json.dumps(list(writers)))
    _fsync(tmp)
    os.replace(tmp, folder / COMMIT)
    _fsync(folder)
    finish(folder)
    return folder


def member(folder: str | Path, name: str) -> Path:
    """The path to read ``name`` from: its committed ``.next`` while a save is being finished."""
    folder = Path(folder)
    nxt = folder / (name + NEXT)
    if (folder / COMMIT).exists() and nxt.exists():
        return nxt
    return folder / name


def read_json(path: Path, error: type[Exception], what: str, text: bytes | None = None) -> dict:
    """The JSON object in ``path`` (or in ``text``, its bytes already read)."""
    try:
        meta = json.loads(path.read_bytes() if text is None else text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise error(f"{path}: the {what}'s config is unreadable ({e}); the folder is damaged: "
                    "save or copy it again (a run folder: resume from a copy under checkpoints/)") from None
    if not isinstance(meta, dict):
        raise error(f"{path}: the {what}'s config must be a JSON object, got {type(meta).__name__}")
    return meta


def read_folder(folder: str | Path, version, error: type[Exception], what: str, hint: str = "",
                digest: bool = False) -> tuple[dict, dict] | tuple[dict, dict, str]:
    """The folder's config (format version checked) and its tensors; ``error`` names what is wrong.
    With ``digest``, also the SHA-256 (hex) over the very bytes parsed, weights then config, so it
    names what was loaded even if a save replaces the files meanwhile."""
    from safetensors import SafetensorError
    from safetensors.torch import load as load_bytes

    folder = Path(folder)
    cfg_path, w_path = member(folder, CONFIG), member(folder, WEIGHTS)
    missing = [p.name for p in (cfg_path, w_path) if not p.exists()]
    if missing:
        raise error(f"{folder}: {what} folder is missing {', '.join(missing)}{hint}")
    try:
        cfg_bytes = cfg_path.read_bytes()
    except OSError as e:
        raise error(f"{cfg_path}: the {what}'s config is unreadable ({e}); copy the folder again") from None
    meta = read_json(cfg_path, error, what, text=cfg_bytes)
    if meta.get("format_version") != version:
        raise error(f"{cfg_path}: {what} format version {meta.get('format_version')}, this openmoo reads {version}")
    try:
        w_bytes = w_path.read_bytes()
        state = load_bytes(w_bytes)
    except (SafetensorError, OSError, ValueError) as e:
        raise error(f"{w_path}: not a readable safetensors file ({e}); the weights are truncated or damaged: copy them again") from None
    if not digest:
        return meta, state
    return meta, state, hashlib.sha256(w_bytes + cfg_bytes).hexdigest()


def load_into(module, state: dict, folder: str | Path, error: type[Exception]) -> None:
    """``module.load_state_dict(state)``, a mismatch reported as ``error`` naming the folder."""
    try:
        module.load_state_dict(state)
    except RuntimeError as e:
        raise error(f"{folder}: weights do not match the config ({str(e).splitlines()[0]} ...)") from None


def weights_digest(folder: str | Path) -> str:
    """A short content hash of the folder's weights file (what an evaluation was run with)."""
    h = hashlib.sha256()
    with open(member(folder, WEIGHTS), "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]
