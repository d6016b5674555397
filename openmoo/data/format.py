"""The on-disk demonstration dataset (format version 1).

Layout of a dataset folder::

    DIR/
      dataset.json              format version, catalog, simulator and camera settings, collection plan
      episodes/000000.zip       one file per episode slot, written atomically (tmp file + rename)
      episodes/000001.zip
      detections/<detector>/000000.json   first-frame detections and mask, filled in by the detector
                                          (added later, beside the episodes; never rewrites them)

An episode file is an uncompressed zip (so any member can be read without the others) holding:

    meta.json        instruction, skill, split, seed, target object ids and names, success, reason,
                     steps, all objects in the scene, expert noise, format version
    proprio.npy      float32 (T, 8)   TCP position, quaternion, jaw gap before each action
    action.npy       float32 (T, 7)   the expert's clean action label at each step
    executed.npy     float32 (T, 7)   what was sent to the simulator (label + recovery noise)
    terminate.npy    uint8   (T,)     1 on the last step if the expert declared the task done
    seg0.png         uint16 PNG       first-frame segmentation + 1 (0 = background)
    rgb/0000.png ... uint8 PNG (H, W, 3), frame t is what the camera saw before action t

PNG gives lossless compression per frame and random access to any (episode, step): reading frame
``t`` decodes one member. Training windows are the last ``k`` frames up to ``t``; at the start of an
episode the window is padded by repeating frame 0 (and ``pad_mask`` says which slots are padding).
"""

from __future__ import annotations

import collections
import hashlib
import io
import json
import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

FORMAT_VERSION = 1
EPISODE_DIR = "episodes"
EPISODE_NAME = re.compile(r"^\d{6}\.zip$")  # what episode_path writes: the slot number
# per-step label arrays: (columns, or None for one value per step)
LABELS = {"proprio": 8, "action": 7, "executed": 7, "terminate": None}


class DatasetError(ValueError):
    pass


def episode_path(root: Path, index: int) -> Path:
    return Path(root) / EPISODE_DIR / f"{index:06d}.zip"


def _npy_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def _png_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


@dataclass
class EpisodeRecord:
    """One episode in memory, as the collector produces it."""

    meta: dict
    rgb: list[np.ndarray]
    proprio: np.ndarray
    action: np.ndarray
    executed: np.ndarray
    terminate: np.ndarray
    seg0: np.ndarray


# Every member gets the same date (the zip format's earliest) rather than the clock's: the same
# episode is the same bytes whenever and wherever it is written (local workers, a Ray cluster, a rerun).
_MEMBER_DATE = (1980, 1, 1, 0, 0, 0)


def _member(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_MEMBER_DATE)
    info.external_attr = 0o600 << 16  # the permissions writestr gives a member named by a string
    return info


def write_episode(root: Path, index: int, rec: EpisodeRecord) -> Path:
    """Write atomically: a crash leaves either no file or a complete one."""
    path = episode_path(root, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    meta = dict(rec.meta, format_version=FORMAT_VERSION, steps=len(rec.rgb))
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as z:
        z.writestr(_member("meta.json"), json.dumps(meta))
        z.writestr(_member("proprio.npy"), _npy_bytes(rec.proprio.astype(np.float32)))
        z.writestr(_member("action.npy"), _npy_bytes(rec.action.astype(np.float32)))
        z.writestr(_member("executed.npy"), _npy_bytes(rec.executed.astype(np.float32)))
        z.writestr(_member("terminate.npy"), _npy_bytes(rec.terminate.astype(np.uint8)))
        z.writestr(_member("seg0.png"), _png_bytes((rec.seg0 + 1).astype(np.uint16)))
        for t, frame in enumerate(rec.rgb):
            z.writestr(_member(f"rgb/{t:04d}.png"), _png_bytes(frame))
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


_REFILL = "; delete the file and run the same `moo collect` command again to refill its slot"


def label_problem(name: str, a: np.ndarray, steps: int) -> str | None:
    """What is wrong with a label array of an episode of ``steps`` steps (None: nothing)."""
    from openmoo.action import ACTION_HIGH, ACTION_LOW

    cols = LABELS[name]
    shape = (steps,) if cols is None else (steps, cols)
    if a.shape != shape:
        return f"has shape {a.shape}, expected {shape}"
    if not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
        return f"holds {a.dtype} values, expected numbers"
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        return f"holds a non-finite value ({a[tuple(bad)]}) at step {bad[0]}"
    if name == "terminate" and not np.isin(a, (0, 1)).all():
        return f"holds {a[~np.isin(a, (0, 1))][0]}, expected 0 or 1 at every step"
    if name in ("action", "executed"):
        tol = 1e-4
        out = (a < ACTION_LOW - tol) | (a > ACTION_HIGH + tol)
        if out.any():
            t, j = np.argwhere(out)[0]
            return f"holds {a[t, j]:.4g} at step {t}, dimension {j}: outside the action bounds [{ACTION_LOW[j]}, {ACTION_HIGH[j]}]"
    return None


# Episode files kept open at once, across every reader in the process (a dataset of 10,000 episodes
# opened twice, by the trainer and its loader, would pass the usual limit of open files).
MAX_OPEN = 256
_open_files: collections.OrderedDict = collections.OrderedDict()


class EpisodeFile:
    """Lazy reader of one episode file; members are read on demand. The zip is reopened when needed:
    at most ``MAX_OPEN`` episode files stay open in a process (least recently used closed first)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._zip = None
        try:
            self.meta = json.loads(self._archive().read("meta.json"))
        except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError, EOFError) as e:
            raise DatasetError(f"{self.path}: corrupt or truncated episode file ({e})") from None
        v = self.meta.get("format_version")
        if v != FORMAT_VERSION:
            raise DatasetError(f"{self.path}: episode format version {v}, this openmoo reads {FORMAT_VERSION}")
        self.steps = int(self.meta["steps"])
        names = set(self._archive().namelist())
        missing = [n for n in ("proprio.npy", "action.npy", "terminate.npy", "seg0.png") if n not in names]
        missing += [f"rgb/{t:04d}.png" for t in (0, self.steps - 1) if f"rgb/{t:04d}.png" not in names]
        if missing:
            raise DatasetError(f"{self.path}: missing members {missing}")
        # content key for caches built from this file (frame store, detections): every member's CRC
        # and size, from the zip's directory (no member is read)
        listing = sorted(f"{i.filename}:{i.CRC}:{i.file_size}" for i in self._archive().infolist())
        self.fingerprint = hashlib.sha1("\n".join(listing).encode()).hexdigest()[:16]
        self._arrays: dict[str, np.ndarray] = {}

    def _archive(self) -> zipfile.ZipFile:
        if self._zip is None:
            self._zip = zipfile.ZipFile(self.path)
            _open_files[id(self)] = self
            while len(_open_files) > MAX_OPEN:
                _open_files.popitem(last=False)[1].close()
        else:
            _open_files.move_to_end(id(self), last=True)
        return self._zip

    def _read(self, name: str) -> bytes:
        try:
            return self._archive().read(name)
        except (zipfile.BadZipFile, KeyError, OSError, EOFError) as e:
            raise DatasetError(f"{self.path}: cannot read {name} ({e})") from None

    def array(self, name: str) -> np.ndarray:
        """A label array, checked on first read (shape, type, finite, within the action bounds)."""
        if name not in self._arrays:
            try:
                a = np.load(io.BytesIO(self._read(f"{name}.npy")), allow_pickle=False)
            except ValueError as e:  # object arrays, bad headers
                raise DatasetError(f"{self.path}: {name}.npy is not a plain numeric array ({e}){_REFILL}") from None
            if name in LABELS:
                problem = label_problem(name, a, self.steps)
                if problem:
                    raise DatasetError(f"{self.path}: {name}.npy {problem}{_REFILL}")
            self._arrays[name] = a
        return self._arrays[name]

    def rgb(self, t: int) -> np.ndarray:
        if not 0 <= t < self.steps:
            raise IndexError(f"{self.path}: step {t} out of range 0..{self.steps - 1}")
        return np.asarray(Image.open(io.BytesIO(self._read(f"rgb/{t:04d}.png"))).convert("RGB"))

    def seg0(self) -> np.ndarray:
        return np.asarray(Image.open(io.BytesIO(self._read("seg0.png")))).astype(np.int32) - 1

    def verify(self) -> None:
        """Read every member and check its CRC (slow; `moo dataset check`)."""
        try:
            bad = self._archive().testzip()
        except (zipfile.BadZipFile, OSError, EOFError) as e:
            raise DatasetError(f"{self.path}: {e}") from None
        if bad is not None:
            raise DatasetError(f"{self.path}: member {bad} is corrupt (CRC mismatch)")
        for n in LABELS:
            self.array(n)

    def close(self) -> None:
        if self._zip is not None:
            self._zip.close()
            self._zip = None
            _open_files.pop(id(self), None)
