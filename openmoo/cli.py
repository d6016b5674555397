"""`moo`: the openmoo command line. Each subcommand parses its arguments and calls the library.

    moo catalog                         # objects with their splits (the paper's Table 1)
    moo catalog --json                  # the same as JSON
    moo catalog --sheet sheet.png       # a picture of every object with its name
    moo run "pick red soda can" --video out/run.mp4
    moo bench-expert --episodes 100 --workers 2
"""

from __future__ import annotations

import argparse
import json
import sys


def _catalog(args) -> int:
    from openmoo.catalog import SPLITS, load_catalog

    cat = load_catalog(args.catalog)
    objs = list(cat)
    if args.split:
        objs = cat.split(args.split)
    if args.sheet:
        from openmoo.sim.sheet import contact_sheet

        print(f"wrote {contact_sheet(objs, args.sheet)} ({len(objs)} objects)")
        return 0
    if args.json:
        print(json.dumps({"catalog": cat.name, "objects": [o.to_json() for o in objs]}, indent=1))
        return 0
    short = {"pick": "P", "move_near": "M", "knock_over": "K", "place_upright": "U", "place_into": "I"}
    print(f"{'id':28s} {'name':28s} {'category':15s} {'split':16s} {'seen':5s} skills (P pick, M move, K knock, U upright, I into;"
          " t target, r reference, c container)")
    for o in objs:
        sk = " ".join(short[s] + "".join(r[0] for r in roles) for s, roles in o.skills.items())
        print(f"{o.id:28s} {o.name:28s} {o.category:15s} {o.split:16s} {'yes' if o.eval_seen else '':5s} {sk}")
    counts = {s: len(cat.split(s)) for s in SPLITS}
    print(f"\n{len(cat)} objects in {len(cat.categories)} categories; " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


def _run(args) -> int:
    from openmoo.rollout import run_instruction

    res = run_instruction(args.instruction, policy=args.policy, seed=args.seed, distractors=args.scene_objects,
                          variant=args.variant, video=args.video, catalog_files=tuple(args.catalog))
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(f"{res['instruction']!r} with {res['policy']}: {'SUCCESS' if res['success'] else 'FAILURE'} "
              f"after {res['steps']} steps ({res['reason']})")
        if "video" in res:
            print(f"video: {res['video']}  first frame: {res['first_frame']}")
    return 0 if res["success"] else 1


def _bench_expert(args) -> int:
    from openmoo.sim.bench import bench_expert, format_report

    skills = args.skills.split(",")
    splits = args.splits.split(",")
    rep = bench_expert(args.episodes, args.workers, skills, splits, speed_steps=args.speed_steps)
    print(json.dumps(rep, indent=1) if args.json else format_report(rep, skills, splits))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="moo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("catalog", help="list catalog objects and splits")
    c.add_argument("--json", action="store_true")
    c.add_argument("--sheet", metavar="PNG", help="render a contact sheet of the objects")
    c.add_argument("--split", help="only this split")
    c.add_argument("--catalog", action="append", default=[], metavar="FILE", help="extra catalog file (repeatable)")
    c.set_defaults(fn=_catalog)

    r = sub.add_parser("run", help="run one instruction in the simulator and record a video")
    r.add_argument("instruction", help='e.g. "pick red soda can"')
    r.add_argument("--policy", default="expert")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--scene-objects", nargs="+", metavar="OBJ", help="distractors to put in the scene")
    r.add_argument("--variant", default="default", help="scene variant (table texture, environment)")
    r.add_argument("--video", metavar="PATH", help="write an .mp4 or .gif (and a .png of the first frame)")
    r.add_argument("--catalog", action="append", default=[], metavar="FILE")
    r.add_argument("--json", action="store_true")
    r.set_defaults(fn=_run)

    b = sub.add_parser("bench-expert", help="simulator speed and expert success table")
    b.add_argument("--episodes", type=int, default=100, help="episodes per skill x split")
    b.add_argument("--workers", type=int, default=1)
    b.add_argument("--skills", default="pick,move_near,knock_over,place_upright,place_into")
    b.add_argument("--splits", default="train,unseen_object,unseen_category")
    b.add_argument("--speed-steps", type=int, default=300)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=_bench_expert)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except (ValueError, RuntimeError) as e:  # bad input: say what was expected, no traceback
        print(f"moo {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
