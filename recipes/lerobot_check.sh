#!/usr/bin/env bash
# Load a `moo dataset export --format lerobot` folder with lerobot's own LeRobotDataset, in a virtual
# environment of its own, and print a frame and its labels.
#
#   recipes/lerobot_check.sh out/pick-lerobot     # an existing export
#   recipes/lerobot_check.sh                      # collects 3 pick episodes and exports them first
#
# lerobot pins torch < 2.11 and torchvision, so it never goes into the project's venv: this builds
# $VENV (default /tmp/lerobot-check-venv) and installs $LEROBOT there (default lerobot 0.4.x, whose
# LeRobotDataset v3.0 layout the export follows). That downloads several GB (torch, torchvision,
# torchcodec, ...) the first time. PIP_ARGS passes more pip options (e.g. an --index-url for CPU torch).
# Decoding: VIDEO_BACKEND=pyav (PyAV ships its own FFmpeg) or torchcodec (lerobot's default where it
# is installed; it needs the system's FFmpeg libraries, e.g. `apt-get install ffmpeg`). Empty: lerobot chooses.
#
# Environment: MOO (the project's command, default .venv/bin/moo, only to make the example export),
# VENV, LEROBOT, PIP_ARGS, VIDEO_BACKEND (default pyav), PYTHON (to build the venv, default python3).
set -euo pipefail
MOO=${MOO:-.venv/bin/moo}
VENV=${VENV:-/tmp/lerobot-check-venv}
LEROBOT=${LEROBOT:-lerobot>=0.4,<0.5}
VIDEO_BACKEND=${VIDEO_BACKEND-pyav}
PYTHON=${PYTHON:-python3}

export_dir=${1:-}
if [ -z "$export_dir" ]; then
  work=$(mktemp -d /tmp/lerobot-check.XXXXXX)
  $MOO collect --out "$work/d" --skills pick --split core --episodes 3 --seed 4
  $MOO dataset export "$work/d" --format lerobot --out "$work/lerobot"
  export_dir=$work/lerobot
fi
[ -f "$export_dir/meta/info.json" ] || { echo "$export_dir: no meta/info.json (not a LeRobot dataset)" >&2; exit 2; }

if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON" -m venv "$VENV"
fi
# shellcheck disable=SC2086  # PIP_ARGS is word-split on purpose
"$VENV/bin/pip" install -q ${PIP_ARGS:-} "$LEROBOT"
"$VENV/bin/pip" show lerobot | head -2

# The root is a local folder: nothing is fetched from the Hub (offline makes a wrong path fail fast
# instead of retrying a download for a minute).
HF_HUB_OFFLINE=1 "$VENV/bin/python" - "$export_dir" "$VIDEO_BACKEND" <<'EOF'
import json
import sys
from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from PIL import Image

root, backend = Path(sys.argv[1]), sys.argv[2] or None
ds = LeRobotDataset("local/openmoo", root=root, video_backend=backend)  # repo_id: a local name only
print(ds)
meta = ds.meta
print(f"codebase {meta.info['codebase_version']}, fps {ds.fps}, {ds.num_episodes} episodes, {ds.num_frames} frames, "
      f"{meta.total_tasks} tasks, video keys {meta.video_keys}, backend {ds.video_backend}")
assert len(ds) == meta.total_frames == sum(meta.episodes["length"])

# one frame from the middle of the second episode (or the first, if there is one), with its labels
e = min(1, ds.num_episodes - 1)
ep = meta.episodes[e]
i = (ep["dataset_from_index"] + ep["dataset_to_index"]) // 2
item = ds[i]
img = item["observation.image"]  # float32 (3, H, W) in [0, 1], decoded from the video
h, w, _ = meta.features["observation.image"]["shape"]
assert tuple(img.shape) == (3, h, w) and 0 <= float(img.min()) and float(img.max()) <= 1
print(f"\nframe {i}: episode {item['episode_index'].item()}, frame_index {item['frame_index'].item()}, "
      f"timestamp {item['timestamp'].item():.2f} s, task {item['task']!r}")
for key in ("observation.state", "action", "executed_action", "next.done"):
    names = meta.features[key]["names"]
    values = item[key].tolist() if item[key].ndim else [item[key].item()]
    print(f"  {key:18s}" + (" ".join(f"{n}={v:+.4f}" for n, v in zip(names, values)) if names else f" {values}"))
print(f"  observation.image  {tuple(img.shape)} mean {img.mean().item():.3f}")
png = Path("/tmp/lerobot_check_frame.png")
Image.fromarray((img.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)).save(png)
print(f"  (the frame: {png})")

# openmoo's per-episode columns ride along in meta/episodes; the task is the episode's instruction
om = json.loads(ep["openmoo/meta"])
assert item["task"] == om["instruction"], (item["task"], om["instruction"])
print(f"  openmoo/meta: skill {om['skill']}, split {om['split']}, success {om['success']} ({om['reason']})")

# what a policy trains on: a short history of frames and a chunk of actions, padded at episode ends
ds2 = LeRobotDataset("local/openmoo", root=root, video_backend=backend,
                     delta_timestamps={"observation.image": [-1 / ds.fps, 0.0], "action": [0.0, 1 / ds.fps, 2 / ds.fps]})
w_item = ds2[ep["dataset_from_index"]]  # first frame of the episode: the previous one is padding
print(f"\nwindow at the episode start: observation.image {tuple(w_item['observation.image'].shape)} "
      f"pad {w_item['observation.image_is_pad'].tolist()}, action {tuple(w_item['action'].shape)} pad {w_item['action_is_pad'].tolist()}")
assert w_item["observation.image_is_pad"].tolist() == [True, False]

# every frame of the first three episodes and the last decodes at its timestamp (lerobot's tolerance: 1e-4 s)
eps = sorted({*range(min(3, ds.num_episodes)), ds.num_episodes - 1})
n = 0
for k in eps:
    for j in range(meta.episodes[k]["dataset_from_index"], meta.episodes[k]["dataset_to_index"]):
        ds[j]
        n += 1
print(f"\n{n} frames of episodes {eps} decoded within lerobot's timestamp tolerance: OK")
EOF
