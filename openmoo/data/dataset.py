"""Reading datasets: validation on open, random access, training windows, statistics.

    ds = Dataset("data/paper")                 # validates the header and every episode file
    ep = ds.episode(3)                         # EpisodeFile: .meta, .steps, .rgb(t), .array("action")
    w = ds.window(3, t=10, history=6)          # last 6 frames up to step 10 and the action at 10
    len(ds.steps())                            # every (episode, step) pair, for sampling
"""

from __future__ import annotations

import collections
import hashlib
import json
import os
from functools import cached_property
from pathlib import Path

import numpy as np

from openmoo.data.format import EPISODE_DIR, EPISODE_NAME, FORMAT_VERSION, DatasetError, EpisodeFile


def window_indices(t: int, history: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices of the window ending at step t, padded with 0 at the episode start, and which slots are padding."""
    idx = np.arange(t - history + 1, t + 1)
    return np.clip(idx, 0, None), idx < 0


class Dataset:
    def __init__(self, root: str | Path, include_failures: bool = False):
        self.root = Path(root)
        header = self.root / "dataset.json"
        if not header.exists():
            raise DatasetError(f"{self.root} is not an openmoo dataset (no dataset.json)")
        try:
            self.header = json.loads(header.read_text())
        except json.JSONDecodeError as e:
            raise DatasetError(f"{header}: not valid JSON ({e})") from None
        v = self.header.get("format_version")
        if v != FORMAT_VERSION:
            raise DatasetError(f"{header}: dataset format version {v}, this openmoo reads {FORMAT_VERSION}")
        folders = [self.root / EPISODE_DIR] + ([self.root / "failures" / EPISODE_DIR] if include_failures else [])
        paths = []
        for folder in folders:
            found = sorted(folder.glob("*.zip"))
            stray = [p for p in found if not EPISODE_NAME.match(p.name)]
            if stray:
                raise DatasetError(f"{stray[0]}: not an episode slot name (000000.zip ...); {len(stray)} such file(s) in {folder}. "
                                   "Move them out of the dataset (a copy would train twice on the same episode)")
            paths += found
        self.paths = paths
        self._files: dict[int, EpisodeFile] = {}
        seen: dict[str, Path] = {}
        for i in range(len(paths)):  # opening checks each file's directory, version and members
            key = self.episode(i).fingerprint
            if key in seen:
                raise DatasetError(f"{paths[i]}: the same episode as {seen[key]} (identical contents); delete one of them")
            seen[key] = paths[i]

    @property
    def content_key(self) -> str:
        """A short hash of every episode file's contents, in order (keys the decoded frame store)."""
        return hashlib.sha1("".join(self.episode(i).fingerprint for i in range(len(self))).encode()).hexdigest()[:12]

    def __len__(self) -> int:
        return len(self.paths)

    def episode(self, i: int) -> EpisodeFile:
        if i not in self._files:
            self._files[i] = EpisodeFile(self.paths[i])
        return self._files[i]

    @cached_property
    def metas(self) -> list[dict]:
        return [self.episode(i).meta for i in range(len(self))]

    def steps(self) -> list[tuple[int, int]]:
        return [(i, t) for i in range(len(self)) for t in range(self.episode(i).steps)]

    def window(self, i: int, t: int, history: int = 6) -> dict:
        """The last ``history`` frames up to step t (oldest first) and the labels at each.

        At the start of an episode the window is padded by repeating frame 0 and its proprio;
        ``pad`` is True for padded slots (their actions repeat step 0's and should not be trained on)."""
        ep = self.episode(i)
        idx, pad = window_indices(t, history)
        decoded = {int(j): ep.rgb(int(j)) for j in np.unique(idx)}  # padding repeats frame 0: decode it once
        rgb = np.stack([decoded[int(j)] for j in idx])
        return {
            "rgb": rgb,  # (history, H, W, 3) uint8
            "proprio": ep.array("proprio")[idx],  # (history, 8)
            "action": ep.array("action")[idx],  # (history, 7): label at each slot
            "terminate": ep.array("terminate")[idx],  # (history,)
            "pad": pad,
            "episode": i,
            "step": t,
        }

    def frame_store(self, progress: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Every episode's RGB frames decoded once into one uint8 array, memory-mapped from
        ``DIR/cache/frames-<episodes>-<steps>-<content key>.npy`` (built on first use, atomically;
        processes training on the same dataset share it through the page cache). The key hashes
        every episode file's member CRCs, so a changed, swapped or replaced episode rebuilds it (and
        stores built for other contents are removed).

        Returns (frames (total_steps, H, W, 3), offsets (episodes + 1,)): episode i's frame t is
        ``frames[offsets[i] + t]``."""
        lengths = np.array([self.episode(i).steps for i in range(len(self))], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        path = self.root / "cache" / f"frames-{len(self)}-{int(offsets[-1])}-{self.content_key}.npy"
        if not path.exists():
            from tqdm import tqdm

            h, w, _ = self.episode(0).rgb(0).shape
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=(int(offsets[-1]), h, w, 3))
            for i in tqdm(range(len(self)), desc="decoding frames", unit="ep", disable=not progress):
                ep = self.episode(i)
                for t in range(ep.steps):
                    out[offsets[i] + t] = ep.rgb(t)
            out.flush()
            del out
            os.replace(tmp, path)
            for stale in path.parent.glob("frames-*.npy"):  # built from other contents: never read again
                if stale != path:
                    stale.unlink()
        return np.load(path, mmap_mode="r"), offsets

    def stats(self) -> dict:
        by_skill = collections.Counter(m["skill"] for m in self.metas)
        by_object = collections.Counter(m["targets"][0] for m in self.metas)
        by_skill_object: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
        for m in self.metas:
            by_skill_object[m["targets"][0]][m["skill"]] += 1
        sizes = [p.stat().st_size for p in self.paths]
        steps = [m["steps"] for m in self.metas]
        skipped = len(list((self.root / EPISODE_DIR).glob("*.skip")))
        return {
            "episodes": len(self),
            "skipped_slots": skipped,
            "steps": int(sum(steps)),
            "mean_steps": float(np.mean(steps)) if steps else 0.0,
            "bytes": int(sum(sizes)),
            "bytes_per_episode": float(np.mean(sizes)) if sizes else 0.0,
            "success": int(sum(m["success"] for m in self.metas)),
            "per_skill": dict(by_skill),
            "per_split": dict(collections.Counter(m["split"] for m in self.metas)),
            "per_object": dict(by_object.most_common()),
            "per_object_skill": {k: dict(v) for k, v in by_skill_object.items()},
        }


def check(root: str | Path) -> list[str]:
    """Every problem in a dataset folder, one line each (empty list: all good)."""
    root = Path(root)
    problems = []
    try:
        header = json.loads((root / "dataset.json").read_text())
        if header.get("format_version") != FORMAT_VERSION:
            problems.append(f"{root / 'dataset.json'}: format version {header.get('format_version')}, expected {FORMAT_VERSION}")
    except (OSError, json.JSONDecodeError) as e:
        problems.append(f"{root / 'dataset.json'}: {e}")
    seen: dict[str, Path] = {}
    for p in sorted((root / EPISODE_DIR).glob("*.zip")):
        if not EPISODE_NAME.match(p.name):
            problems.append(f"{p}: not an episode slot name (000000.zip ...): move it out of the dataset")
            continue
        try:
            ep = EpisodeFile(p)
            ep.verify()
            ep.close()
        except DatasetError as e:
            problems.append(str(e))
            continue
        if ep.fingerprint in seen:
            problems.append(f"{p}: the same episode as {seen[ep.fingerprint]} (identical contents): delete one of them")
        seen[ep.fingerprint] = p
    for p in sorted((root / EPISODE_DIR).glob("*.tmp*")):
        problems.append(f"{p}: unfinished write (removed by the next `moo collect`)")
    return problems


PLOT_OBJECTS = 200  # the chart's bars at most: the objects with the most episodes (a generated pool has 1,000)


def plot_stats(stats: dict, path: str | Path, title: str = "") -> Path:
    """Bar chart of episodes per target object, stacked by skill (the paper's object-distribution
    figure); with more than ``PLOT_OBJECTS`` objects, those with the most episodes (``stats`` as
    ``Dataset.stats`` gives them: ``per_object`` most episodes first)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objs = list(stats["per_object"])[:PLOT_OBJECTS]
    shown = "" if len(objs) == len(stats["per_object"]) else f" (the {len(objs)} with the most episodes shown)"
    skills = sorted(stats["per_skill"], key=lambda s: -stats["per_skill"][s])
    fig, ax = plt.subplots(figsize=(max(8, 0.16 * len(objs) + 2), 4.5))
    bottom = np.zeros(len(objs))
    for s in skills:
        vals = np.array([stats["per_object_skill"][o].get(s, 0) for o in objs], dtype=float)
        ax.bar(range(len(objs)), vals, bottom=bottom, label=f"{s} ({stats['per_skill'][s]})", width=0.8)
        bottom += vals
    ax.set_xticks(range(len(objs)))
    ax.set_xticklabels([o.replace("_", " ") for o in objs], rotation=90, fontsize=6)
    ax.set_ylabel("episodes")
    ax.set_title((title or f"{stats['episodes']} episodes, {len(stats['per_object'])} target objects") + shown)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


TALL_M = 0.10  # a tall object: its catalog shape stands at least this high (recipes/grasp_check.py's tall band)
TALL_GRASPS = ("pick", "move_near", "place_into")  # skills that grasp their first object as it stands (knock-over
# pushes it, place-upright grasps it lying)


def tall_targets(ds: Dataset) -> np.ndarray:
    """bool per episode: whether it grasps a tall object as it stands (a skill of ``TALL_GRASPS``
    whose first instruction object's catalog shape is at least ``TALL_M`` high in its own frame:
    soda cans, bottles, cereal boxes), for ``moo train --tall-weight``. Objects the default
    catalog does not hold (a user's) count as not tall."""
    tall = tall_objects()
    return np.array([meta["skill"] in TALL_GRASPS and tall(meta["targets"][0]) for meta in ds.metas], bool)


def known_skills() -> list[str]:
    """The registered skills' names (``openmoo.sim.skills.SKILLS``), for checking ``--skill-weight``."""
    from openmoo.sim.skills import SKILLS

    return list(SKILLS)


def skill_weights(ds: Dataset, weights: dict[str, float]) -> np.ndarray:
    """float per episode: its skill's weight in ``weights`` (1 for a skill not named), for
    ``moo train --skill-weight``."""
    return np.array([float(weights.get(meta["skill"], 1.0)) for meta in ds.metas])


def tall_objects():
    """A function: catalog object id -> whether its shape stands at least ``TALL_M`` high in its own
    frame (False for an id the default catalog does not hold); heights are looked up once each."""
    from openmoo.catalog import CatalogError, load_catalog

    cat, heights = load_catalog(), {}

    def tall(obj_id: str) -> bool:
        if obj_id not in heights:
            try:
                shape = cat.get(obj_id).shape
                heights[obj_id] = float(shape.hi[2] - shape.lo[2])
            except CatalogError:
                heights[obj_id] = 0.0
        return heights[obj_id] >= TALL_M

    return tall
