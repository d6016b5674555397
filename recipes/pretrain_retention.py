"""How much of an encoder's pretraining survives fine-tuning.

    python recipes/pretrain_retention.py --renders data/renders --encoder runs/encoder --run runs/moo-pre --baseline runs/moo

The pretraining heads (`moo pretrain-encoder`, saved in its pretrain_state.pt) read the held-out
render file through the pretrained encoder and through the fine-tuned run's encoder; and how far
each encoder's weights moved, as the norm of the change over the norm of the start (BatchNorm
running statistics and FiLM left out): the fine-tuned run's from the pretrained weights, and a run
trained from random weights (``--baseline``, same seed and preset) from its random start.
"""

from __future__ import annotations

import argparse
import json

import torch
from safetensors.torch import load_file

from openmoo import pretrain as pt
from openmoo.policy import ENCODER_WEIGHTS, PolicyConfig, load_policy, make_policy


def moved(start: dict, end: dict) -> float:
    keys = [k for k in start if start[k].is_floating_point() and "films" not in k and "running" not in k]
    num = sum(float((end[k] - start[k]).float().norm() ** 2) for k in keys)
    return (num / sum(float(start[k].float().norm() ** 2) for k in keys)) ** 0.5


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--renders", required=True)
    p.add_argument("--encoder", required=True, help="a `moo pretrain-encoder --out` folder")
    p.add_argument("--run", required=True, help="a `moo train --init-encoder` run from it")
    p.add_argument("--baseline", help="a run of the same preset trained from random weights")
    p.add_argument("--baseline-seed", type=int, default=0, help="that run's --seed (default 0)")
    args = p.parse_args()
    val = pt.load_renders(args.renders, held_out=True)
    st = torch.load(f"{args.encoder}/{pt.STATE}", weights_only=False)
    model = pt.EncoderPretrainer(make_policy(PolicyConfig(**st["config"])))
    model.load_state_dict(st["model"])
    out = {"pretrained": pt.measure(model, val)}
    run = load_policy(args.run)
    model.policy.encoder.load_state_dict(run.encoder.state_dict())
    out["fine-tuned"] = pt.measure(model, val)
    pre = load_file(f"{args.encoder}/{ENCODER_WEIGHTS}")
    out["moved_from_pretrained"] = moved(pre, run.encoder.state_dict())
    if args.baseline:
        base = load_policy(args.baseline)
        torch.manual_seed(args.baseline_seed)  # as `moo train --seed` does before it builds the policy
        start = make_policy(base.config).encoder.state_dict()  # the encoder is the first module built: its start is the seed's
        out["baseline_moved_from_random"] = moved(start, base.encoder.state_dict())
    print(json.dumps({k: ({m: round(x, 3) for m, x in v.items()} if isinstance(v, dict) else round(v, 3)) for k, v in out.items()}, indent=1))


if __name__ == "__main__":
    main()
