"""Weights folders (``config.json`` + ``model.safetensors``), read with the same checks for every
kind of model openmoo ships: the detector (miniowl) and the policies."""

from __future__ import annotations

import json
from pathlib import Path

CONFIG, WEIGHTS = "config.json", "model.safetensors"


def read_folder(folder: str | Path, version, error: type[Exception], what: str, hint: str = "") -> tuple[dict, dict]:
    """The folder's config (format version checked) and its tensors; ``error`` names what is wrong."""
    from safetensors.torch import load_file

    folder = Path(folder)
    cfg_path, w_path = folder / CONFIG, folder / WEIGHTS
    missing = [p.name for p in (cfg_path, w_path) if not p.exists()]
    if missing:
        raise error(f"{folder}: {what} folder is missing {', '.join(missing)}{hint}")
    meta = json.loads(cfg_path.read_text())
    if meta.get("format_version") != version:
        raise error(f"{cfg_path}: {what} format version {meta.get('format_version')}, this openmoo reads {version}")
    return meta, load_file(str(w_path))


def load_into(module, state: dict, folder: str | Path, error: type[Exception]) -> None:
    """``module.load_state_dict(state)``, a mismatch reported as ``error`` naming the folder."""
    try:
        module.load_state_dict(state)
    except RuntimeError as e:
        raise error(f"{folder}: weights do not match the config ({str(e).splitlines()[0]} ...)") from None
