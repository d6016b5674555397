"""LeRobot datasets: export an openmoo dataset in the LeRobotDataset v3.0 layout, and read such an
export back into openmoo's format.

    moo dataset export data/paper --format lerobot --out out/paper-lerobot
    moo dataset import out/paper-lerobot --out data/paper-again

    export_lerobot("data/paper", "out/paper-lerobot")      # -> summary dict (episodes, frames, bytes, seconds)
    import_lerobot("out/paper-lerobot", "data/paper-again")

The layout is LeRobotDataset ``codebase_version`` "v3.0" as lerobot 0.4.4 writes and reads it
(``lerobot/datasets/utils.py``, ``lerobot_dataset.py``, ``video_utils.py``, ``compute_stats.py``)::

    OUT/meta/info.json                                  fps, features, totals, path templates, splits
    OUT/meta/tasks.parquet                              one row per distinct instruction (pandas index = task)
    OUT/meta/episodes/chunk-000/file-000.parquet        one row per episode: length, frame range, video span, stats
    OUT/meta/stats.json                                 per-feature min/max/mean/std/count/q01..q99
    OUT/meta/openmoo.json                               openmoo's own: dataset.json, video settings (lerobot ignores it)
    OUT/data/chunk-000/file-000.parquet                 one row per frame
    OUT/videos/observation.image/chunk-000/file-000.mp4 every episode's frames, one after another

Episodes are never split across files; a new data file / video file starts when the current one
passes ``data_files_mb`` / ``video_files_mb`` (lerobot's 100 / 200 MB), up to ``chunks_size`` files
per chunk folder.

What maps to what (openmoo episode member -> LeRobot):

    rgb/TTTT.png      observation.image   video (H, W, 3): h264 yuv420p crf 18 (``video="h264-lossless"``: exact RGB)
    proprio.npy       observation.state   float32 (8,)  x y z qw qx qy qz gap
    action.npy        action              float32 (7,)  the clean expert label (dx dy dz droll dpitch dyaw gripper)
    executed.npy      executed_action     float32 (7,)  what the simulator received (label + recovery noise)
    terminate.npy     next.done           bool    (1,)  the expert declared the task done on this step
    meta.instruction  task / task_index   tasks.parquet
    meta.json         openmoo/meta        per episode (meta/episodes): the whole meta, as JSON
    seg0.png          openmoo/seg0        per episode: the first-frame segmentation PNG (uint16, + 1)
    episode slot      openmoo/slot        per episode: the file number (000123.zip -> 123)
    detections/<tag>/NNNNNN.json  openmoo/detections  per episode: {tag: cache record}, JSON ("{}" when none)
    (mask)            openmoo/masks       per episode: {tag: {"shape": [H, W], "dots": [[row, col, value]]}
                                          or null when an object was not found}: the paper's dot mask
                                          rendered from those boxes (a dense mask would be 64 kB per episode)

``executed_action`` is named so that LeRobot's policies, which take every feature whose key starts
with "action" as an action and "observation" as an input, see it as neither.

Labels round-trip exactly (float32 and 0/1 values, every episode's meta, segmentation, detections,
the dataset header). Frames do only with ``video="h264-lossless"``; the default h264 is lossy
(measured: mean |error| 2.4 of 255, PSNR 33 dB), and an imported dataset holds the decoded frames
(its ``dataset.json`` says which under ``imported``). Detection records are carried over with their
``episode`` key set to the new file's fingerprint (the old one kept as ``source_episode``), so
training on the import uses the boxes found on the original frames.

pyarrow is imported only here, when a LeRobot dataset is read or written: ``pip install 'openmoo[lerobot]'``.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
from PIL import Image

from openmoo.action import ACTION_NAMES, CONTROL_HZ
from openmoo.data.dataset import Dataset
from openmoo.data.format import LABELS, DatasetError, EpisodeFile, EpisodeRecord, write_episode
from openmoo.mask import ObjectNotFound, render_mask

CODEBASE_VERSION = "v3.0"  # LeRobotDataset format version (lerobot's CODEBASE_VERSION)
LEROBOT_RELEASE = "0.4.4"  # the lerobot release whose source the layout below was read from
EXPORT_VERSION = 1  # version of openmoo's own additions (meta/openmoo.json, openmoo/* columns)

CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
OPENMOO_META = "meta/openmoo.json"

IMAGE_KEY = "observation.image"
STATE_NAMES = ("x", "y", "z", "qw", "qx", "qy", "qz", "gap")
# openmoo label -> (LeRobot feature, dtype, shape, names)
LABEL_FEATURES = {
    "proprio": ("observation.state", "float32", (8,), list(STATE_NAMES)),
    "action": ("action", "float32", (7,), list(ACTION_NAMES)),
    "executed": ("executed_action", "float32", (7,), list(ACTION_NAMES)),
    "terminate": ("next.done", "bool", (1,), None),
}
# lerobot's DEFAULT_FEATURES, in its order
INDEX_FEATURES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64", "task_index": "int64"}
# How the camera video is encoded (`--video`). lerobot writes libsvtav1 yuv420p crf 30 by default; h264
# decodes everywhere (torchcodec, PyAV, browsers, the Hub's viewer). g=2 is lerobot's keyframe interval
# (cheap random access); no B-frames, so frame k's timestamp is exactly k / fps. Measured on 55 frames
# of 128x128 picks (3 episodes): "h264" 1.9 kB/frame, mean |error| 2.4 grey levels, PSNR 33 dB (yuv420p's
# halved colour resolution is most of it: yuv444p at the same crf gives 42 dB); "h264-lossless" 8.4
# kB/frame, exact (the episode zips' PNGs take ~13 kB/frame).
VIDEO_CODECS = {
    "h264": {"codec": "h264", "encoder": "libx264", "crf": 18, "g": 2, "pix_fmt": "yuv420p", "stream_pix_fmt": "yuv420p",
             "lossless": False},
    # RGB H.264 at crf 0: frames round-trip exactly (PyAV decodes them bit-exact). Its stream is planar
    # RGB ("gbrp"), which most browsers cannot play and lerobot's get_video_pixel_channels does not
    # know: reading works, lerobot tools that re-probe videos (aggregate, edit) may refuse it.
    "h264-lossless": {"codec": "h264", "encoder": "libx264rgb", "crf": 0, "g": 2, "pix_fmt": "rgb24", "stream_pix_fmt": "gbrp",
                      "lossless": True},
}
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)  # lerobot's DEFAULT_QUANTILES, stored as q01 ... q99
CHUNKS_SIZE, DATA_FILES_MB, VIDEO_FILES_MB = 1000, 100, 200  # lerobot's defaults


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise RuntimeError("reading or writing LeRobot datasets needs pyarrow: pip install 'openmoo[lerobot]' "
                           "(or pip install 'pyarrow>=15')") from None
    return pa, pq


# ------------------------------------------------------------------------------ shared helpers
def _new_folder(out: Path) -> Path:
    """A temporary sibling of ``out`` to write into; ``out`` itself must not exist or be empty."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise DatasetError(f"{out} exists and is not an empty folder: give a new one (nothing is overwritten)")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    return tmp


def _finish(tmp: Path, out: Path) -> None:
    if out.exists():
        out.rmdir()  # empty (checked before writing)
    os.replace(tmp, out)


def _next_file(chunk: int, file: int, chunks_size: int) -> tuple[int, int]:
    """lerobot's update_chunk_file_indices: file numbers fill a chunk folder, then the next chunk."""
    return (chunk + 1, 0) if file == chunks_size - 1 else (chunk, file + 1)


def _stats(a: np.ndarray) -> dict[str, np.ndarray]:
    """lerobot's per-feature statistics over frames (axis 0), quantiles exact."""
    a = a.astype(np.float64).reshape(len(a), -1)
    out = {"min": a.min(0), "max": a.max(0), "mean": a.mean(0), "std": a.std(0), "count": np.array([len(a)])}
    for q, v in zip(QUANTILES, np.quantile(a, QUANTILES, axis=0)):
        out[f"q{round(q * 100):02d}"] = v
    return out


def _image_stats(hist: np.ndarray, frames: int) -> dict[str, np.ndarray]:
    """Per-channel statistics of uint8 frames from their histograms (3, 256), scaled to [0, 1] and
    shaped (3, 1, 1) as lerobot stores image stats (exact: every pixel of every frame counts, where
    lerobot samples frames); ``count`` is the number of frames."""
    v = np.arange(256, dtype=np.float64)
    n = hist.sum(1)
    mean = (hist * v).sum(1) / n
    std = np.sqrt(np.maximum((hist * v**2).sum(1) / n - mean**2, 0))
    present = hist > 0
    out = {"min": present.argmax(1).astype(np.float64), "max": 255 - present[:, ::-1].argmax(1).astype(np.float64), "mean": mean,
           "std": std}
    cdf = np.cumsum(hist, 1)
    for q in QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.array([np.searchsorted(cdf[c], q * n[c]) for c in range(3)], np.float64)
    out = {k: (x / 255).reshape(3, 1, 1) for k, x in out.items()}
    out["count"] = np.array([frames])
    return out


def _frame_hist(frames: np.ndarray) -> np.ndarray:
    return np.stack([np.bincount(frames[..., c].ravel(), minlength=256) for c in range(3)]).astype(np.int64)


def _json_stats(stats: dict) -> dict:
    return {feat: {k: v.tolist() for k, v in s.items()} for feat, s in stats.items()}


def _detections(ds: Dataset) -> list[dict[str, dict]]:
    """Per episode, the cached detection records (``DIR/detections/<tag>/NNNNNN.json``) that were made
    from this very file with its queries (stale ones, which training would redo, are left out)."""
    out: list[dict[str, dict]] = [{} for _ in range(len(ds))]
    folder = ds.root / "detections"
    tags = sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
    for i, path in enumerate(ds.paths):
        ep = ds.episode(i)
        for tag in tags:
            try:
                rec = json.loads((folder / tag / f"{path.stem}.json").read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError):
                continue
            if isinstance(rec, dict) and rec.get("episode") == ep.fingerprint and rec.get("queries") == ep.meta["target_names"] \
                    and {"boxes", "image_size"} <= rec.keys():
                out[i][tag] = rec
    return out


def _mask_dots(rec: dict) -> dict | None:
    """The dot mask of a detection record as its non-zero pixels (None: an object was not found)."""
    try:
        m = render_mask(rec["boxes"], rec["image_size"], rec["image_size"])
    except ObjectNotFound:
        return None
    rows, cols = np.nonzero(m)
    return {"shape": list(m.shape), "dots": [[int(r), int(c), float(m[r, c])] for r, c in zip(rows, cols)]}


# ------------------------------------------------------------------------------ export
class _VideoFiles:
    """Frames appended to ``videos/<key>/chunk-CCC/file-FFF.mp4``; a new file once one passes the limit."""

    def __init__(self, root: Path, key: str, fps: int, video: dict, limit_bytes: float, chunks_size: int):
        self.root, self.key, self.fps, self.video, self.limit, self.chunks_size = root, key, fps, video, limit_bytes, chunks_size
        self.chunk, self.file, self.frames, self.writer, self.path = 0, 0, 0, None, None

    def add(self, frames: np.ndarray) -> dict:
        if self.writer is not None and self.path.stat().st_size >= self.limit:
            self.close()
            self.chunk, self.file = _next_file(self.chunk, self.file, self.chunks_size)
            self.frames = 0
        if self.writer is None:
            import imageio_ffmpeg

            self.path = self.root / VIDEO_PATH.format(video_key=self.key, chunk_index=self.chunk, file_index=self.file)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            h, w = frames.shape[1:3]
            self.writer = imageio_ffmpeg.write_frames(
                str(self.path), (w, h), fps=self.fps, codec=self.video["encoder"], pix_fmt_out=self.video["pix_fmt"], quality=None,
                macro_block_size=1, ffmpeg_log_level="error",
                output_params=["-crf", str(self.video["crf"]), "-g", str(self.video["g"]), "-bf", "0"])
            self.writer.send(None)
        for f in frames:
            self.writer.send(np.ascontiguousarray(f))
        start = self.frames
        self.frames += len(frames)
        # timestamps in the file are frame / fps exactly (what lerobot's get_video_duration_in_s sums to)
        return {f"videos/{self.key}/chunk_index": self.chunk, f"videos/{self.key}/file_index": self.file,
                f"videos/{self.key}/from_timestamp": start / self.fps, f"videos/{self.key}/to_timestamp": self.frames / self.fps}

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class _DataFiles:
    """Frame rows appended to ``data/chunk-CCC/file-FFF.parquet`` (one row group per episode)."""

    def __init__(self, root: Path, schema, limit_bytes: float, chunks_size: int):
        self.root, self.schema, self.limit, self.chunks_size = root, schema, limit_bytes, chunks_size
        self.chunk, self.file, self.bytes, self.writer = 0, 0, 0, None

    def add(self, table) -> dict:
        _, pq = _pyarrow()
        if self.writer is not None and self.bytes + table.nbytes > self.limit:  # lerobot: uncompressed size
            self.close()
            self.chunk, self.file = _next_file(self.chunk, self.file, self.chunks_size)
            self.bytes = 0
        if self.writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(path, self.schema, compression="snappy")
        self.writer.write_table(table)
        self.bytes += table.nbytes
        return {"data/chunk_index": self.chunk, "data/file_index": self.file}

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def _features(h: int, w: int, fps: int, video: dict) -> dict:
    """info.json's features: the camera video, the labels, then lerobot's index columns."""
    feats = {IMAGE_KEY: {"dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"],
                         "info": {"video.height": h, "video.width": w, "video.codec": video["codec"], "video.pix_fmt": video["stream_pix_fmt"],
                                  "video.is_depth_map": False, "video.fps": fps, "video.channels": 3, "has_audio": False}}}
    for key, dtype, shape, names in LABEL_FEATURES.values():
        feats[key] = {"dtype": dtype, "shape": list(shape), "names": names}
    for key, dtype in INDEX_FEATURES.items():
        feats[key] = {"dtype": dtype, "shape": [1], "names": None}
    return feats


def _frame_schema(pa, features: dict):
    """The data parquet's schema, as `datasets` writes lerobot's features (Value -> scalar, 1-d -> fixed-size list),
    with the `huggingface` metadata that lets `datasets` read it without being told the features."""
    fields, hf = [], {}
    for key, ft in features.items():
        if ft["dtype"] == "video":
            continue
        scalar = {"float32": pa.float32(), "int64": pa.int64(), "bool": pa.bool_()}[ft["dtype"]]
        if ft["shape"] == [1]:
            fields.append(pa.field(key, scalar))
            hf[key] = {"dtype": ft["dtype"], "_type": "Value"}
        else:
            fields.append(pa.field(key, pa.list_(scalar, ft["shape"][0])))
            hf[key] = {"feature": {"dtype": ft["dtype"], "_type": "Value"}, "length": ft["shape"][0], "_type": "List"}
    return pa.schema(fields, metadata={"huggingface": json.dumps({"info": {"features": hf}})})


def _write_tasks(pa, pq, tasks: list[str], path: Path) -> None:
    """meta/tasks.parquet as lerobot writes it with pandas: ``task_index`` and the task string as the
    DataFrame's index (lerobot reads ``tasks.iloc[i].name`` and ``tasks.loc[task]``). pandas is not
    needed here: its index is a column plus the ``pandas`` schema metadata that pd.read_parquet follows."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
                    {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "__index_level_0__": pa.array(tasks, pa.string())})
    pq.write_table(table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)}), path)


def export_lerobot(root: str | Path, out: str | Path, video: str = "h264", progress: bool = True, data_files_mb: float = DATA_FILES_MB,
                   video_files_mb: float = VIDEO_FILES_MB, chunks_size: int = CHUNKS_SIZE) -> dict:
    """Write the dataset at ``root`` as a LeRobotDataset v3.0 folder ``out`` (new or empty; written to
    a temporary sibling and renamed, so an interrupted export leaves no half-written folder).
    ``video`` names an entry of VIDEO_CODECS."""
    if video not in VIDEO_CODECS:
        raise ValueError(f"unknown video encoding {video!r}: choose one of {sorted(VIDEO_CODECS)}")
    pa, pq = _pyarrow()
    t0 = time.time()
    ds = Dataset(root)
    if len(ds) == 0:
        raise DatasetError(f"{ds.root} has no episodes to export")
    out = Path(out)
    tmp = _new_folder(out)
    try:
        summary = _export(pa, pq, ds, tmp, video, progress, data_files_mb, video_files_mb, chunks_size)
        _finish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    summary.update(out=str(out), seconds=time.time() - t0, bytes=sum(p.stat().st_size for p in out.rglob("*") if p.is_file()))
    return summary


def _export(pa, pq, ds: Dataset, root: Path, codec: str, progress: bool, data_files_mb: float, video_files_mb: float,
            chunks_size: int) -> dict:
    from tqdm import tqdm

    video = VIDEO_CODECS[codec]
    fps = int(ds.header.get("simulator", {}).get("control_hz", CONTROL_HZ))
    h, w = ds.episode(0).rgb(0).shape[:2]
    if (h % 2 or w % 2) and video["pix_fmt"] == "yuv420p":
        raise DatasetError(f"{ds.root}: frames are {h}x{w}; the video's yuv420p needs even sizes")
    features = _features(h, w, fps, video)
    schema = _frame_schema(pa, features)
    detections = _detections(ds)
    tasks: dict[str, int] = {}
    videos = _VideoFiles(root, IMAGE_KEY, fps, video, video_files_mb * 2**20, chunks_size)
    data = _DataFiles(root, schema, data_files_mb * 2**20, chunks_size)
    rows, columns, hist, frames_total = [], {k: [] for k in schema.names}, np.zeros((3, 256), np.int64), 0
    try:
        for e in tqdm(range(len(ds)), desc="export", unit="ep", disable=not progress):
            ep = ds.episode(e)
            frames = np.stack([ep.rgb(t) for t in range(ep.steps)])
            if frames.shape[1:3] != (h, w):
                raise DatasetError(f"{ep.path}: frames are {frames.shape[1]}x{frames.shape[2]}, episode 0's are {h}x{w}")
            task = tasks.setdefault(ep.meta["instruction"], len(tasks))
            n = ep.steps
            cols = _frame_columns(ep, e, frames_total, task, fps)
            table = pa.table({k: _column(pa, cols[k], schema.field(k).type) for k in schema.names}, schema=schema)
            ep_hist = _frame_hist(frames)
            hist += ep_hist
            ep_stats = {k: _stats(cols[k]) for k in schema.names}
            ep_stats[IMAGE_KEY] = _image_stats(ep_hist, n)
            row = {"episode_index": e, "tasks": [ep.meta["instruction"]], "length": n, **data.add(table),
                   "dataset_from_index": frames_total, "dataset_to_index": frames_total + n, **videos.add(frames),
                   "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0, **_openmoo_columns(ep, detections[e])}
            rows.append(row | {f"stats/{feat}/{k}": v.tolist() for feat, st in ep_stats.items() for k, v in st.items()})
            for k in schema.names:
                columns[k].append(cols[k])
            frames_total += n
            ep.close()
    finally:
        videos.close()
        data.close()

    stats = {k: _stats(np.concatenate(columns[k])) for k in schema.names}
    stats[IMAGE_KEY] = _image_stats(hist, frames_total)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "openmoo_mocap_gripper",
        "total_episodes": len(ds),
        "total_frames": frames_total,
        "total_tasks": len(tasks),
        "chunks_size": chunks_size,
        "data_files_size_in_mb": data_files_mb,
        "video_files_size_in_mb": video_files_mb,
        "fps": fps,
        "splits": {"train": f"0:{len(ds)}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "features": features,
    }
    extras = {"format": "openmoo-lerobot", "version": EXPORT_VERSION, "lerobot_release": LEROBOT_RELEASE,
              "dataset": ds.header, "source": str(ds.root), "video": dict(video, name=codec), "image_key": IMAGE_KEY,
              "labels": {label: spec[0] for label, spec in LABEL_FEATURES.items()},
              "exported": time.strftime("%Y-%m-%dT%H:%M:%S")}
    _write_meta(pa, pq, root, info, extras, rows, list(tasks), stats)
    return {"episodes": len(ds), "frames": frames_total, "tasks": len(tasks), "video": codec,
            "with_detections": sum(bool(d) for d in detections), "fps": fps}


def _frame_columns(ep: EpisodeFile, e: int, start: int, task: int, fps: int) -> dict[str, np.ndarray]:
    """One episode's rows of the data table: lerobot's index columns and the labels."""
    n = ep.steps
    cols = {"timestamp": np.arange(n, dtype=np.float32) / np.float32(fps), "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, e, np.int64), "index": np.arange(start, start + n, dtype=np.int64),
            "task_index": np.full(n, task, np.int64)}
    for label, (key, dtype, _, _) in LABEL_FEATURES.items():
        cols[key] = ep.array(label).astype(dtype)
    return cols


def _openmoo_columns(ep: EpisodeFile, detections: dict[str, dict]) -> dict:
    """What the episode table carries for openmoo: enough to rebuild the episode file and its caches."""
    return {"openmoo/slot": int(ep.path.stem), "openmoo/meta": json.dumps(ep.meta), "openmoo/seg0": _png(ep.seg0() + 1),
            "openmoo/detections": json.dumps(detections),
            "openmoo/masks": json.dumps({tag: _mask_dots(rec) for tag, rec in detections.items()})}


def _write_meta(pa, pq, root: Path, info: dict, extras: dict, rows: list[dict], tasks: list[str], stats: dict) -> None:
    """meta/: info.json, tasks.parquet, the episode table, stats.json and openmoo's openmoo.json."""
    meta = root / "meta"
    path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), path, compression="snappy")
    _write_tasks(pa, pq, tasks, meta / "tasks.parquet")
    (meta / "stats.json").write_text(json.dumps(_json_stats(stats), indent=4))
    (meta / "info.json").write_text(json.dumps(info, indent=4))
    (root / OPENMOO_META).write_text(json.dumps(extras, indent=1))


def _column(pa, a: np.ndarray, typ):
    if pa.types.is_fixed_size_list(typ):
        return pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1), typ.value_type), typ.list_size)
    return pa.array(a.reshape(-1) if a.ndim > 1 else a, typ)


def _png(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(a.astype(np.uint16)).save(buf, format="PNG")
    return buf.getvalue()


# ------------------------------------------------------------------------------ import
def read_info(src: str | Path) -> dict:
    """meta/info.json of a LeRobot v3.0 dataset, with its version and path templates checked."""
    src = Path(src)
    path = src / "meta" / "info.json"
    if not path.exists():
        raise DatasetError(f"{src} is not a LeRobot dataset (no meta/info.json)")
    try:
        info = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: not valid JSON ({e})") from None
    v = info.get("codebase_version")
    if v != CODEBASE_VERSION:
        raise DatasetError(f"{path}: LeRobot codebase_version {v!r}; this openmoo reads {CODEBASE_VERSION!r} "
                           "(older datasets convert with lerobot's convert_dataset_v21_to_v30)")
    missing = [k for k in ("fps", "features", "total_episodes", "total_frames", "data_path", "video_path") if k not in info]
    if missing:
        raise DatasetError(f"{path}: missing {missing}")
    return info


def import_lerobot(src: str | Path, out: str | Path, progress: bool = True) -> dict:
    """Rebuild an openmoo dataset at ``out`` (new or empty) from a LeRobot export written by
    :func:`export_lerobot`. Labels, metas, segmentations and detections come back exactly; frames are
    the video's decoded frames. The export's own rules (totals, frame ranges, row order, frame counts
    of the videos) are checked first, and each problem names the file."""
    _, pq = _pyarrow()
    t0 = time.time()
    src, out = Path(src), Path(out)
    info = read_info(src)
    extras_path = src / OPENMOO_META
    if not extras_path.exists():
        raise DatasetError(f"{src} has no {OPENMOO_META}: only exports written by `moo dataset export` can be read back "
                           "(a LeRobot dataset from elsewhere has no instructions, skills or scenes to rebuild episodes from)")
    extras = json.loads(extras_path.read_text())
    if extras.get("format") != "openmoo-lerobot" or extras.get("version") != EXPORT_VERSION:
        raise DatasetError(f"{extras_path}: format {extras.get('format')!r} version {extras.get('version')}, "
                           f"this openmoo reads openmoo-lerobot version {EXPORT_VERSION}")
    episodes = _read_episodes(pq, src, info)
    labels = _read_frames(pq, src, info, episodes)
    tmp = _new_folder(out)
    try:
        header = dict(extras["dataset"], imported={"from": f"LeRobotDataset {CODEBASE_VERSION}", "path": str(src),
                                                   "frames": "exact (lossless video)" if extras["video"].get("lossless") else
                                                   f"decoded from {extras['video']['codec']} {extras['video']['pix_fmt']} video (lossy)",
                                                   "created": time.strftime("%Y-%m-%dT%H:%M:%S")})
        (tmp / "dataset.json").write_text(json.dumps(header, indent=1))
        _write_episodes(tmp, src, info, episodes, labels, progress)
        Dataset(tmp)  # the rebuilt dataset opens (versions, members, no duplicates)
        _finish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"out": str(out), "episodes": len(episodes), "frames": int(sum(r["length"] for r in episodes)), "seconds": time.time() - t0}


def _read_episodes(pq, src: Path, info: dict) -> list[dict]:
    files = sorted((src / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not files:
        raise DatasetError(f"{src}: no meta/episodes/chunk-*/file-*.parquet")
    rows = []
    for f in files:
        cols = [c for c in pq.read_schema(f).names if not c.startswith("stats/")]
        rows += pq.read_table(f, columns=cols).to_pylist()
    rows.sort(key=lambda r: r["episode_index"])
    need = {"episode_index", "length", "dataset_from_index", "dataset_to_index", "data/chunk_index", "data/file_index",
            f"videos/{IMAGE_KEY}/chunk_index", f"videos/{IMAGE_KEY}/file_index", f"videos/{IMAGE_KEY}/from_timestamp",
            "openmoo/slot", "openmoo/meta", "openmoo/seg0", "openmoo/detections"}
    missing = need - set(rows[0]) if rows else need
    if missing:
        raise DatasetError(f"{files[0]}: missing columns {sorted(missing)}")
    if [r["episode_index"] for r in rows] != list(range(len(rows))) or len(rows) != info["total_episodes"]:
        raise DatasetError(f"{src}: episode indices {[r['episode_index'] for r in rows][:10]}... are not 0..{info['total_episodes'] - 1}")
    at = 0
    for r in rows:
        if r["dataset_from_index"] != at or r["dataset_to_index"] - r["dataset_from_index"] != r["length"] or r["length"] < 1:
            raise DatasetError(f"{src}: episode {r['episode_index']} covers frames {r['dataset_from_index']}..{r['dataset_to_index']} "
                               f"with length {r['length']}; expected to start at {at}")
        at = r["dataset_to_index"]
    if at != info["total_frames"]:
        raise DatasetError(f"{src}: the episodes hold {at} frames, meta/info.json says total_frames {info['total_frames']}")
    return rows


def _read_frames(pq, src: Path, info: dict, episodes: list[dict]) -> dict[str, np.ndarray]:
    """Every frame row, in index order, checked against the episode table; returns label arrays."""
    paths = sorted({(r["data/chunk_index"], r["data/file_index"]) for r in episodes})
    tables = []
    for c, f in paths:
        p = src / info["data_path"].format(chunk_index=c, file_index=f)
        if not p.exists():
            raise DatasetError(f"{p}: missing (meta/episodes points to it)")
        tables.append(pq.read_table(p))
    names = set(tables[0].column_names)
    need = {spec[0] for spec in LABEL_FEATURES.values()} | set(INDEX_FEATURES)
    if not need <= names:
        raise DatasetError(f"{src}: data files lack columns {sorted(need - names)}")

    def col(name):
        arr = [t.column(name).combine_chunks() for t in tables]
        flat = [a.flatten() if hasattr(a, "flatten") else a for a in arr]
        return np.concatenate([a.to_numpy(zero_copy_only=False) for a in flat])

    index = col("index")
    if not np.array_equal(index, np.arange(info["total_frames"])):
        raise DatasetError(f"{src}: data rows' index is not 0..{info['total_frames'] - 1} in order ({len(index)} rows)")
    ep_index, frame_index = col("episode_index"), col("frame_index")
    for r in episodes:
        sl = slice(r["dataset_from_index"], r["dataset_to_index"])
        if (ep_index[sl] != r["episode_index"]).any() or not np.array_equal(frame_index[sl], np.arange(r["length"])):
            raise DatasetError(f"{src}: rows {sl.start}..{sl.stop - 1} are not frames 0..{r['length'] - 1} of episode {r['episode_index']}")
    n = info["total_frames"]
    out = {label: col(key).reshape(n, *shape) for label, (key, _, shape, _) in LABEL_FEATURES.items()}
    out["terminate"] = out["terminate"].reshape(n).astype(np.uint8)  # bool (n, 1) -> the episode format's uint8 (T,)
    task_of = _tasks(pq, src)
    task_index = col("task_index")
    for r in episodes:
        instruction = json.loads(r["openmoo/meta"])["instruction"]
        used = {task_of.get(int(t)) for t in np.unique(task_index[r["dataset_from_index"]:r["dataset_to_index"]])}
        if used != {instruction}:
            raise DatasetError(f"{src}: episode {r['episode_index']}'s frames have tasks {sorted(map(str, used))}, its instruction is {instruction!r}")
    return out


def _tasks(pq, src: Path) -> dict[int, str]:
    """task_index -> task from meta/tasks.parquet (the task is the pandas index, or a ``task`` column)."""
    path = src / "meta" / "tasks.parquet"
    if not path.exists():
        raise DatasetError(f"{path}: missing")
    t = pq.read_table(path)
    pandas_meta = json.loads((t.schema.metadata or {}).get(b"pandas", b"{}"))
    index = pandas_meta.get("index_columns") or []
    name = "task" if "task" in t.column_names else (index[0] if index and isinstance(index[0], str) else None)
    if name is None or "task_index" not in t.column_names:
        raise DatasetError(f"{path}: expected task_index and the task strings (pandas index or a task column), found {t.column_names}")
    return dict(zip(t.column("task_index").to_pylist(), t.column(name).to_pylist()))


def _decoded_episodes(path: Path, eps: list[dict], fps: int):
    """(episode row, frames) for the episodes stored in one video file, decoded in one pass."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
    meta = next(reader)
    w, h = meta["size"]
    pos = 0
    try:
        for r in sorted(eps, key=lambda r: r[f"videos/{IMAGE_KEY}/from_timestamp"]):
            start = round(r[f"videos/{IMAGE_KEY}/from_timestamp"] * fps)
            if start < pos:
                raise DatasetError(f"{path}: episode {r['episode_index']} starts at frame {start}, inside the previous episode")
            frames = []
            for raw in reader:
                if pos >= start:
                    frames.append(np.frombuffer(raw, np.uint8).reshape(h, w, 3))
                pos += 1
                if len(frames) == r["length"]:
                    break
            if len(frames) != r["length"]:
                raise DatasetError(f"{path}: {pos} frames decoded, episode {r['episode_index']} needs frames {start}..{start + r['length'] - 1}")
            yield r, frames
        extra = sum(1 for _ in reader)
        if extra:
            raise DatasetError(f"{path}: {extra} frame(s) after the last episode's")
    finally:
        reader.close()


def _write_episodes(root: Path, src: Path, info: dict, episodes: list[dict], labels: dict, progress: bool) -> None:
    from tqdm import tqdm

    slots = [int(r["openmoo/slot"]) for r in episodes]
    if len(set(slots)) != len(slots):
        raise DatasetError(f"{src}: two episodes have the same openmoo/slot (episode file number)")
    by_file: dict[tuple[int, int], list[dict]] = {}
    for r in episodes:
        by_file.setdefault((r[f"videos/{IMAGE_KEY}/chunk_index"], r[f"videos/{IMAGE_KEY}/file_index"]), []).append(r)
    bar = tqdm(total=len(episodes), desc="import", unit="ep", disable=not progress)
    for (c, f), eps in sorted(by_file.items()):
        path = src / info["video_path"].format(video_key=IMAGE_KEY, chunk_index=c, file_index=f)
        if not path.exists():
            raise DatasetError(f"{path}: missing (meta/episodes points to it)")
        for r, frames in _decoded_episodes(path, eps, int(info["fps"])):
            sl = slice(r["dataset_from_index"], r["dataset_to_index"])
            meta = json.loads(r["openmoo/meta"])
            seg0 = np.asarray(Image.open(io.BytesIO(r["openmoo/seg0"]))).astype(np.int32) - 1
            rec = EpisodeRecord(meta=meta, rgb=frames, proprio=labels["proprio"][sl], action=labels["action"][sl],
                                executed=labels["executed"][sl], terminate=labels["terminate"][sl], seg0=seg0)
            path_out = write_episode(root, int(r["openmoo/slot"]), rec)
            ep = EpisodeFile(path_out)
            for name in LABELS:
                ep.array(name)  # the label checks of the episode format (shape, finite, bounds)
            for tag, det in json.loads(r["openmoo/detections"]).items():
                det_path = root / "detections" / tag / f"{path_out.stem}.json"
                det_path.parent.mkdir(parents=True, exist_ok=True)
                det_path.write_text(json.dumps(dict(det, episode=ep.fingerprint, source_episode=det["episode"])))
            ep.close()
            bar.update(1)
    bar.close()
