"""LeRobot export and import: the LeRobotDataset v3.0 layout's own rules, read with pyarrow and
imageio (not with our reader), and a round trip that keeps every label exactly."""

import json
import shutil
import sys

import imageio_ffmpeg
import numpy as np
import pytest

from openmoo.cli import main
from openmoo.data import Dataset, collect, make_plan
from openmoo.data.lerobot import LABEL_FEATURES, export_lerobot, import_lerobot

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

LABELS = ("proprio", "action", "executed", "terminate")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """3 pick episodes with the oracle's first-frame detections cached beside them."""
    from openmoo.windows import episode_masks

    root = tmp_path_factory.mktemp("lerobot") / "d"
    collect(root, make_plan(["pick"], "core", None, seed=4), 3, progress=False)
    masks = episode_masks(Dataset(root), "oracle", 128)
    assert all(m is not None for m in masks)
    return root


@pytest.fixture(scope="module")
def export(source):
    out = source.parent / "lerobot"
    assert main(["dataset", "export", str(source), "--format", "lerobot", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def imported(export):
    out = export.parent / "back"
    assert main(["dataset", "import", str(export), "--out", str(out)]) == 0
    return out


def _frames(ds: Dataset) -> np.ndarray:
    return np.concatenate([np.stack([ds.episode(i).rgb(t) for t in range(ds.episode(i).steps)]) for i in range(len(ds))])


def _decode(path) -> np.ndarray:
    reader = imageio_ffmpeg.read_frames(str(path))
    w, h = next(reader)["size"]
    return np.stack([np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in reader])


def _episodes(root) -> list[dict]:
    return pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()


# ------------------------------------------------------------------------------ the format's rules
def test_info_json(source, export):
    ds = Dataset(source)
    info = json.loads((export / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10
    assert info["total_episodes"] == len(ds) == 3
    assert info["total_frames"] == sum(ds.episode(i).steps for i in range(len(ds)))
    assert info["total_tasks"] == len({m["instruction"] for m in ds.metas})
    assert info["chunks_size"] == 1000 and info["splits"] == {"train": "0:3"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    f = info["features"]
    img = f["observation.image"]
    assert img["dtype"] == "video" and img["shape"] == [128, 128, 3] and img["names"] == ["height", "width", "channels"]
    assert img["info"]["video.codec"] == "h264" and img["info"]["video.fps"] == 10 and img["info"]["video.pix_fmt"] == "yuv420p"
    assert f["observation.state"] == {"dtype": "float32", "shape": [8], "names": ["x", "y", "z", "qw", "qx", "qy", "qz", "gap"]}
    assert f["action"]["shape"] == [7] and f["action"]["names"][-1] == "gripper"
    assert f["executed_action"]["shape"] == [7] and f["next.done"] == {"dtype": "bool", "shape": [1], "names": None}
    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert f[k]["shape"] == [1]
    # the files the templates name exist
    assert (export / info["data_path"].format(chunk_index=0, file_index=0)).exists()
    assert (export / info["video_path"].format(video_key="observation.image", chunk_index=0, file_index=0)).exists()
    assert {p.name for p in (export / "meta").iterdir()} >= {"info.json", "stats.json", "tasks.parquet", "episodes"}


def test_parquet_tables(source, export):
    ds = Dataset(source)
    info = json.loads((export / "meta" / "info.json").read_text())
    data = pq.read_table(export / "data" / "chunk-000" / "file-000.parquet")
    want = {k for k, ft in info["features"].items() if ft["dtype"] != "video"}
    assert set(data.column_names) == want  # every non-video feature is a column, nothing else
    assert data.schema.field("observation.state").type == pa.list_(pa.float32(), 8)
    assert data.schema.field("action").type == pa.list_(pa.float32(), 7)
    assert data.schema.field("next.done").type == pa.bool_()
    assert data.schema.field("timestamp").type == pa.float32() and data.schema.field("index").type == pa.int64()
    cols = {k: np.array(data.column(k).to_pylist()) for k in want}
    n = info["total_frames"]
    assert data.num_rows == n and np.array_equal(cols["index"], np.arange(n))
    # episode ranges: contiguous, and the rows inside them are that episode's frames 0..length-1
    eps = _episodes(export)
    assert [e["episode_index"] for e in eps] == [0, 1, 2]
    tasks_t = pq.read_table(export / "meta" / "tasks.parquet")
    assert json.loads(tasks_t.schema.metadata[b"pandas"])["index_columns"] == ["__index_level_0__"]  # pandas reads the task as the index
    tasks = dict(zip(tasks_t.column("task_index").to_pylist(), tasks_t.column("__index_level_0__").to_pylist()))
    at = 0
    for e, row in enumerate(eps):
        ep = ds.episode(e)
        assert row["dataset_from_index"] == at and row["dataset_to_index"] == at + row["length"] and row["length"] == ep.steps
        sl = slice(at, at + ep.steps)
        assert (cols["episode_index"][sl] == e).all() and np.array_equal(cols["frame_index"][sl], np.arange(ep.steps))
        assert np.allclose(cols["timestamp"][sl], np.arange(ep.steps) / 10)
        assert {tasks[t] for t in cols["task_index"][sl]} == {ep.meta["instruction"]} and row["tasks"] == [ep.meta["instruction"]]
        assert np.array_equal(cols["observation.state"][sl].astype(np.float32), ep.array("proprio"))
        assert row["videos/observation.image/from_timestamp"] == pytest.approx(at / 10)
        assert row["videos/observation.image/to_timestamp"] == pytest.approx((at + ep.steps) / 10)
        assert row["data/chunk_index"] == row["data/file_index"] == 0
        assert json.loads(row["openmoo/meta"]) == ep.meta and row["openmoo/slot"] == e
        assert np.array(row["stats/observation.state/mean"]) == pytest.approx(ep.array("proprio").mean(0), abs=1e-6)
        at += ep.steps
    assert at == info["total_frames"]


def test_stats_json(source, export):
    ds = Dataset(source)
    stats = json.loads((export / "meta" / "stats.json").read_text())
    info = json.loads((export / "meta" / "info.json").read_text())
    assert set(stats) == set(info["features"])
    proprio = np.concatenate([ds.episode(i).array("proprio") for i in range(len(ds))])
    s = stats["observation.state"]
    assert set(s) == {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
    assert np.allclose(s["mean"], proprio.mean(0)) and np.allclose(s["min"], proprio.min(0)) and s["count"] == [len(proprio)]
    img = {k: np.array(v) for k, v in stats["observation.image"].items()}
    frames = _frames(ds)
    assert img["mean"].shape == (3, 1, 1) and img["count"].tolist() == [len(frames)]
    assert np.allclose(img["mean"].ravel(), frames.reshape(-1, 3).mean(0) / 255)
    assert np.allclose(img["q50"].ravel(), np.quantile(frames.reshape(-1, 3), 0.5, axis=0, method="inverted_cdf") / 255)


def test_video_decodes_with_the_right_frames(source, export):
    frames = _frames(Dataset(source))
    video = _decode(export / "videos" / "observation.image" / "chunk-000" / "file-000.mp4")
    assert video.shape == frames.shape  # one video frame per data row, in order
    err = np.abs(video.astype(int) - frames.astype(int))
    # lossy (h264 yuv420p crf 18; measured: mean 2.4 grey levels, PSNR 33 dB), but frame t is frame t
    assert err.mean() < 5
    shifted = np.abs(video[1:].astype(int) - frames[:-1].astype(int)).mean()
    assert err.mean() < shifted


def test_detections_and_masks_per_episode(source, export):
    from openmoo.windows import episode_masks

    masks = episode_masks(Dataset(source), "oracle", 128)
    for e, row in enumerate(_episodes(export)):
        dets = json.loads(row["openmoo/detections"])
        assert list(dets) == ["oracle-1"]
        cached = json.loads((source / "detections" / "oracle-1" / f"{e:06d}.json").read_text())
        assert dets["oracle-1"] == cached
        m = json.loads(row["openmoo/masks"])["oracle-1"]
        dense = np.zeros(m["shape"], np.float32)
        for r, c, v in m["dots"]:
            dense[r, c] = v
        assert np.array_equal(dense, masks[e])


# ------------------------------------------------------------------------------ round trip
def test_import_keeps_every_label_exactly(source, imported):
    a, b = Dataset(source), Dataset(imported)
    assert len(a) == len(b) and [p.name for p in a.paths] == [p.name for p in b.paths]
    header = json.loads((imported / "dataset.json").read_text())
    assert header.pop("imported")["frames"].startswith("decoded from h264")
    assert header == a.header
    for i in range(len(a)):
        ea, eb = a.episode(i), b.episode(i)
        assert eb.meta == ea.meta
        for k in LABELS:
            assert eb.array(k).dtype == ea.array(k).dtype and np.array_equal(eb.array(k), ea.array(k)), k
        assert np.array_equal(eb.seg0(), ea.seg0())
        old = json.loads((source / "detections" / "oracle-1" / f"{i:06d}.json").read_text())
        new = json.loads((imported / "detections" / "oracle-1" / f"{i:06d}.json").read_text())
        # valid for the new file (training reuses them), made from the original frames
        assert new.pop("episode") == eb.fingerprint and new.pop("source_episode") == old.pop("episode") and new == old
    fa, fb = _frames(a), _frames(b)
    mse = ((fa.astype(float) - fb) ** 2).mean()
    assert 10 * np.log10(255**2 / mse) > 28  # frames come back approximately (measured 33 dB)


def test_lossless_video_and_file_rollover(source, tmp_path):
    """h264-lossless gives the frames back bit-exact; tiny file limits put each episode in its own data
    and video file (what a large dataset gets at 100 / 200 MB), and the import follows the episode table."""
    out = tmp_path / "ll"
    st = export_lerobot(source, out, video="h264-lossless", progress=False, data_files_mb=1e-6, video_files_mb=1e-6, chunks_size=2)
    assert st["episodes"] == 3
    eps = _episodes(out)
    # chunks_size 2: files 0, 1 fill chunk 0, the third starts chunk 1
    assert [(e["data/chunk_index"], e["data/file_index"]) for e in eps] == [(0, 0), (0, 1), (1, 0)]
    assert [(e["videos/observation.image/chunk_index"], e["videos/observation.image/file_index"]) for e in eps] == [(0, 0), (0, 1), (1, 0)]
    assert all(e["videos/observation.image/from_timestamp"] == 0 for e in eps)
    assert (out / "videos" / "observation.image" / "chunk-001" / "file-000.mp4").exists()
    back = import_lerobot(out, tmp_path / "back", progress=False)
    assert back["episodes"] == 3
    a, b = Dataset(source), Dataset(tmp_path / "back")
    assert np.array_equal(_frames(a), _frames(b))
    assert json.loads((tmp_path / "back" / "dataset.json").read_text())["imported"]["frames"] == "exact (lossless video)"
    for i in range(len(a)):
        for k in LABELS:
            assert np.array_equal(a.episode(i).array(k), b.episode(i).array(k))


def test_label_columns_cover_the_episode_format():
    from openmoo.data.format import LABELS as FORMAT_LABELS

    assert set(LABEL_FEATURES) == set(FORMAT_LABELS)


# ------------------------------------------------------------------------------ bad input
def test_bad_input_is_a_named_error(source, export, tmp_path, capsys):
    def fails(argv, words):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert all(w in err for w in words), err

    (tmp_path / "empty").mkdir()
    fails(["dataset", "export", str(tmp_path / "empty"), "--out", str(tmp_path / "o1")], ["not an openmoo dataset"])
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("")
    fails(["dataset", "export", str(source), "--out", str(full)], [str(full), "not an empty folder"])
    fails(["dataset", "export", str(source)], ["needs --out"])
    fails(["dataset", "import", str(source), "--out", str(tmp_path / "o2")], ["not a LeRobot dataset"])
    fails(["dataset", "import", str(export), "--out", str(full)], [str(full), "not an empty folder"])
    # a LeRobot dataset that is not one of our exports, and an export whose totals disagree
    foreign = tmp_path / "foreign"
    shutil.copytree(export, foreign)
    (foreign / "meta" / "openmoo.json").unlink()
    fails(["dataset", "import", str(foreign), "--out", str(tmp_path / "o3")], ["moo dataset export"])
    bad = tmp_path / "bad"
    shutil.copytree(export, bad)
    info = json.loads((bad / "meta" / "info.json").read_text())
    (bad / "meta" / "info.json").write_text(json.dumps(dict(info, total_frames=info["total_frames"] + 1)))
    fails(["dataset", "import", str(bad), "--out", str(tmp_path / "o4")], ["total_frames"])
    (bad / "meta" / "info.json").write_text(json.dumps(dict(info, codebase_version="v2.1")))
    fails(["dataset", "import", str(bad), "--out", str(tmp_path / "o5")], ["v2.1", "v3.0"])
    # nothing half-written was left behind
    assert not any(p.name.startswith(("o1", "o2", "o3", "o4", "o5", ".o")) for p in tmp_path.iterdir())
    assert list(full.iterdir()) == [full / "x"]


def test_missing_pyarrow_names_the_extra(source, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(RuntimeError, match=r"openmoo\[lerobot\]"):
        export_lerobot(source, tmp_path / "o", progress=False)
    assert main(["dataset", "export", str(source), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()

