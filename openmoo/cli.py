"""`moo`: the openmoo command line. Each subcommand parses its arguments and calls the library.

    moo catalog                         # objects with their splits (the paper's Table 1)
    moo catalog --json                  # the same as JSON
    moo catalog --sheet sheet.png       # a picture of every object with its name
    moo run "pick purple eggplant" --video out/run.mp4   # shipped MOO policy + miniowl detector
    moo run "pick purple eggplant" --image-query eggplant.png   # which object: an exemplar crop (or --click X,Y)
    moo bench-expert --episodes 100 --workers 2
    moo collect --out data/paper --mix paper --episodes 5000 --workers 2
    moo dataset stats data/paper        # counts per skill/object + a bar chart PNG
    moo dataset show data/paper --episode 3 --out ep3.gif
    moo dataset check data/paper        # every bad episode, by file
    moo dataset export data/paper --format lerobot --out out/paper-lerobot   # LeRobotDataset v3.0
    moo dataset import out/paper-lerobot --out data/paper-again
    moo detect frame.png "red soda can" --out boxes.png
    moo train --data data/paper --policy moo --out runs/moo
    moo eval --policy moo --policy rt1 --skills all --episodes 50 --workers 2 --out results/main
    moo eval --policy moo --skills pick --modality image --out results/pick-image   # exemplar crops (or click)
    moo eval --instructions free-form --workers 2 --out results/instructions       # free-form phrasings vs unambiguous names
    moo serve                           # the web app: http://127.0.0.1:8765 (needs the serve extra)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from openmoo.argtypes import non_empty, non_negative_int, pixel_point, positive_int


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
    counts = {s: len(cat.split(s)) for s in SPLITS if s != "generated" or cat.split(s)}  # procedural objects: only when added
    print(f"\n{len(cat)} objects in {len(cat.categories)} categories; " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


def _image_query_file(path: str):
    """--image-query: read and checked while parsing, so a bad file is an error naming the flag and the file."""
    from openmoo.detect import DetectorError, ImageQuery

    try:
        return ImageQuery.from_file(path)
    except DetectorError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _run(args) -> int:
    from openmoo.run import read_instruction, run_instruction

    if not args.strict:  # say what the free text was read as before the episode starts (stderr under --json),
        # with each noun mapped to a catalog category ("understood: pick rubber duck (...)  [duck -> rubber duck]")
        print(read_instruction(args.instruction, tuple(args.catalog)), file=sys.stderr if args.json else sys.stdout, flush=True)
    res = run_instruction(args.instruction, policy=args.policy, detector=args.detector, seed=args.seed, distractors=args.scene_objects,
                          variant=args.variant, video=args.video, catalog_files=tuple(args.catalog), image_queries=args.image_query,
                          clicks=args.click, strict=args.strict)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(f"{res['instruction']!r} with {res['policy']}: {'SUCCESS' if res['success'] else 'FAILURE'} "
              f"after {res['steps']} steps ({res['reason']})")
        for box, query in zip(res.get("detections", {}).values(), res.get("queries", [])):
            print(f"  {res['detector']}: {query!r} {'not found' if box is None else f'box {box}'}")
        for name, (x, y) in res.get("clicks", {}).items():
            print(f"  click: {name!r} at {x:g},{y:g} (the mask's dot)")
        if "video" in res:
            print(f"video: {res['video']}  first frame: {res['first_frame']}")
        elif "first_frame" in res:
            print(f"first frame: {res['first_frame']}")
    return 0 if res["success"] else 1


def _port(text: str) -> int:
    port = positive_int(text)
    if port > 65535:
        raise argparse.ArgumentTypeError(f"expected a TCP port, 1 to 65535, got {text!r}")
    return port


def _serve(args) -> int:
    from openmoo.serve import serve

    return serve(host=args.host, port=args.port, workdir=args.workdir)


_GENERATED_KINDS_HELP = ("with --generated: draw the procedural objects from these kinds only (comma-separated: block, cylinder, "
                         "ball, rod, ring, dumbbell, brick, bottle, oval, jar); default every one of them. rod and dumbbell lie "
                         "on their side")
_UPRIGHT_YAW_HELP = ("how the expert's place-upright grasp picks its wrist yaw: nearest (the default: the nearer of the two the "
                     "jaw allows) or top (the object's top always on the same side of the hand, so standing it up is always "
                     "the same quarter turn about the jaw)")
_FALSE_CLOSE_HELP = ("share of episodes in which the executed jaw closes once too early, near the grasp point, before the "
                     "expert would (recovery data for the jaw: the labels stay the expert's, which opens and approaches again)")


def _check_upright_yaw(args) -> None:
    from openmoo.sim.expert import UPRIGHT_YAWS

    if args.upright_yaw not in UPRIGHT_YAWS:
        raise ValueError(f"--upright-yaw is one of {', '.join(UPRIGHT_YAWS)}; got {args.upright_yaw!r}")


def _check_noise(args) -> None:
    """--noise / --noise-near / --descent-slope / --upright-yaw / --false-close (moo collect, moo bench-expert), before any worker starts."""
    for flag, v in (("--noise", args.noise), ("--noise-near", args.noise_near)):
        if not v >= 0:
            raise ValueError(f"{flag} is a standard deviation in metres, >= 0; got {v}")
    _check_upright_yaw(args)
    if not 0.0 <= args.false_close <= 1.0:
        raise ValueError(f"--false-close is a share of episodes, in [0, 1]; got {args.false_close}")
    from openmoo.sim.expert import DESCENT_SLOPE_RANGE

    lo, hi = DESCENT_SLOPE_RANGE
    if not lo <= args.descent_slope <= hi:
        raise ValueError(f"--descent-slope is metres of height per metre of horizontal error, in [{lo:g}, {hi:g}]; got {args.descent_slope}")


def _bench_expert(args) -> int:
    from openmoo.bench_expert import bench_expert, format_report

    _check_noise(args)
    skills = args.skills.split(",")
    splits = args.splits.split(",")
    rep = bench_expert(args.episodes, args.workers, skills, splits, speed_steps=args.speed_steps, noise=args.noise,
                       noise_near=args.noise_near, descent_slope=args.descent_slope, upright_yaw=args.upright_yaw,
                       false_close=args.false_close)
    print(json.dumps(rep, indent=1) if args.json else format_report(rep, skills, splits))
    return 0


def _collect(args) -> int:
    from openmoo.data import collect, make_plan

    _check_noise(args)
    plan = make_plan(args.skills.split(",") if args.skills else None, args.split, args.mix, seed=args.seed, noise=args.noise,
                     noise_near=args.noise_near, descent_slope=args.descent_slope, upright_yaw=args.upright_yaw,
                     false_close=args.false_close, keep_failures=args.keep_failures, image_size=args.image_size, variant=args.variant,
                     generated=args.generated, generated_kinds=args.generated_kinds)
    command = "moo " + " ".join(sys.argv[1:]) if sys.argv[0].endswith("moo") else ""
    st = collect(args.out, plan, args.episodes, workers=args.workers, command=command, ray=args.ray)
    print(f"{args.out}: {st['episodes']} new episodes ({st['skipped']} slots skipped after {plan.max_attempts} failed attempts) "
          f"in {st['seconds']:.0f} s, {st['episodes_per_hour']:.0f} episodes/hour")
    return 0


def _dagger(args) -> int:
    from openmoo.data import collect, make_plan
    from openmoo.episode import policy_detector
    from openmoo.policy import load_named

    if not 0.0 <= args.beta <= 1.0:
        raise ValueError(f"--beta is the expert's share of executed steps, in [0, 1]; got {args.beta}")
    _check_upright_yaw(args)
    load_named(args.policy)  # a bad name or folder fails here, before any file is written
    plan = make_plan(args.skills.split(",") if args.skills else None, args.split, None if args.skills else args.mix, seed=args.seed,
                     max_attempts=1, policy=args.policy, beta=args.beta, detector=policy_detector(args.policy, args.detector),
                     upright_yaw=args.upright_yaw, generated=args.generated, generated_kinds=args.generated_kinds)
    command = "moo " + " ".join(sys.argv[1:]) if sys.argv[0].endswith("moo") else ""
    st = collect(args.out, plan, args.episodes, workers=args.workers, command=command, ray=args.ray)
    print(f"{args.out}: {st['episodes']} relabelled rollouts ({st['skipped']} not started: an object was not found) in {st['seconds']:.0f} s; "
          f"the policy succeeded in {st['policy_success']} of them")
    print(f"continue training on both: moo train --data DEMOS {args.out} --out RUN --resume --steps N")
    return 0


def _dataset(args) -> int:
    from openmoo.data import Dataset, check, plot_stats

    if args.action in ("export", "import"):
        return _dataset_convert(args)
    if args.action == "check":
        problems = check(args.dir)
        for p in problems:
            print(p)
        print(f"{len(problems)} problem(s)")
        return 1 if problems else 0
    ds = Dataset(args.dir)
    if args.action == "stats":
        st = ds.stats()
        png = plot_stats(st, args.plot or str(ds.root / "stats.png"))
        if args.json:
            print(json.dumps(st, indent=1))
            return 0
        print(f"{st['episodes']} episodes, {st['steps']} steps (mean {st['mean_steps']:.1f}), "
              f"{st['bytes'] / 1e6:.1f} MB ({st['bytes_per_episode'] / 1e3:.0f} kB/episode), {st['skipped_slots']} skipped slots")
        print("per skill:  " + ", ".join(f"{k} {v}" for k, v in st["per_skill"].items()))
        print("per split:  " + ", ".join(f"{k} {v}" for k, v in st["per_split"].items()))
        objs = list(st["per_object"].items())  # most episodes first
        more = f", ... and {len(objs) - 40} more objects (--json lists them all)" if len(objs) > 40 else ""
        print("per object: " + ", ".join(f"{k} {v}" for k, v in objs[:40]) + more)
        print(f"chart: {png}")
        return 0
    from openmoo.video import caption, write_video

    if not 0 <= args.episode < len(ds):
        raise ValueError(f"episode {args.episode} out of range: the dataset has {len(ds)} episodes (0..{len(ds) - 1})")
    ep = ds.episode(args.episode)
    m = ep.meta
    frames = [caption(ep.rgb(t), [m["instruction"], f"step {t}  seed {m['seed']}"], scale=3) for t in range(ep.steps)]
    out = args.out or f"episode_{args.episode:06d}.gif"
    print(f"wrote {write_video(out, frames)} ({ep.steps} frames: {m['instruction']!r}, {m['reason']})")
    return 0


def _dataset_convert(args) -> int:
    from openmoo.data.lerobot import export_lerobot, import_lerobot

    if not args.out:
        raise ValueError(f"dataset {args.action} needs --out: a new folder to write")
    if args.action == "export":
        st = export_lerobot(args.dir, args.out, video=args.video)
        print(f"wrote {st['out']}: LeRobotDataset v3.0, {st['episodes']} episodes, {st['frames']} frames, {st['tasks']} tasks, "
              f"{st['bytes'] / 1e6:.1f} MB ({st['video']} video) in {st['seconds']:.1f} s")
    else:
        st = import_lerobot(args.dir, args.out)
        print(f"wrote {st['out']}: {st['episodes']} episodes, {st['frames']} frames in {st['seconds']:.1f} s")
    if args.json:
        print(json.dumps(st, indent=1))
    return 0


def _bench_dataset(args) -> int:
    from openmoo.data.bench import bench_dataset, bench_engines, format_engines, format_report

    if args.ray is not None:
        rep = bench_engines(args.episodes, int(args.workers.split(",")[-1]), args.ray)
        print(json.dumps(rep, indent=1) if args.json else format_engines(rep))
        return 0

    rep = bench_dataset(args.episodes, tuple(int(w) for w in args.workers.split(",")), args.windows)
    print(json.dumps(rep, indent=1) if args.json else format_report(rep))
    return 0


def _train(args) -> int:
    from openmoo.train import train

    out = train(args)
    if int(os.environ.get("RANK", "0")) == 0:  # under torchrun, once
        print(f"checkpoint: {out}")
    return 0


def _pretrain_encoder(args) -> int:
    from openmoo.pretrain import pretrain

    print(f"pretrained encoder: {pretrain(args)}")
    return 0


def _bench_policy(args) -> int:
    from openmoo.policy.bench import bench_preset, bench_trained, format_report

    presets = [] if args.presets == "none" else args.presets.split(",")
    rows = [bench_preset(p, k) for p in presets for k in args.kinds.split(",")] + [bench_trained(p) for p in args.policy or []]
    print(json.dumps(rows, indent=1) if args.json else format_report(rows))
    return 0


def _train_detector(args) -> int:
    from openmoo.detect.training.train import train

    print(f"weights: {train(args)}")
    return 0


def _detect(args) -> int:
    import numpy as np
    from PIL import Image

    from openmoo.detect import make_detector
    from openmoo.instruction import detector_prompt
    from openmoo.video import draw_detections

    try:
        image = np.asarray(Image.open(args.image).convert("RGB"))
    except FileNotFoundError:
        raise ValueError(f"image {args.image!r}: no such file") from None
    except OSError as e:  # PIL's UnidentifiedImageError, a folder, a truncated file
        raise ValueError(f"image {args.image!r} is not an image PIL can read (PNG, JPEG, ...): {e}") from None
    kw = {"path": args.weights} if args.weights and args.detector == "miniowl" else ({"model": args.weights} if args.weights else {})
    det = make_detector(args.detector, **kw)
    results = det.detect(image, [detector_prompt(d) for d in args.descriptions])
    scale = max(1, 384 // image.shape[0])
    for d, r in zip(args.descriptions, results):
        if r.found:
            b = r.best
            print(f"{d!r}: box {tuple(round(v, 1) for v in b.box_xyxy)} score {b.score:.3f}")
        else:
            print(f"{d!r}: not found")
    boxes = [r.best.box_xyxy if r.found else None for r in results]
    scores = [r.best.score if r.found else None for r in results]
    im = Image.fromarray(draw_detections(image, boxes, args.descriptions, scale=scale, scores=scores))
    out = args.out or "detections.png"
    im.save(out)
    print(f"wrote {out}")
    return 0


def _bench_detector(args) -> int:
    import numpy as np

    from openmoo.detect import make_detector
    from openmoo.detect.training.bench import bench_detector, format_report, latency_ms, owlvit_b32_latency_ms
    dets = {n: make_detector(n) for n in args.detectors.split(",") if n}
    if args.sweep:
        from openmoo.detect.training.bench import threshold_sweep

        thresholds = [float(t) for t in args.sweep.split(",")]
        for n, d in dets.items():
            rows = threshold_sweep(d, thresholds, args.scenes, references=args.sweep_references)
            keys = [k for k in rows[0] if k != "threshold"]
            print(f"{n} (current threshold {d.threshold}), calibration scenes\n| threshold (logit) | " + " | ".join(keys) + " |")
            print("|---|" + "---|" * len(keys))
            for r in rows:
                print(f"| {r['threshold']:g} | " + " | ".join(f"{100 * r[k]:.1f} %" for k in keys) + " |")
        return 0
    rep = bench_detector(dets, args.scenes, catalog_files=tuple(args.catalog))
    img = np.random.default_rng(0).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    lat = {f"{n} (128x128, 2 queries, batch 1)": latency_ms(d, img, ["An image of a red soda can", "An image of a blue bowl"]) for n, d in dets.items()}
    if not args.no_owlvit_timing:
        from openmoo.hardware import fast_bf16

        lat[f"owlvit B/32 architecture (random weights, 768x768, 2 queries, {'bf16' if fast_bf16() else 'fp32'})"] = owlvit_b32_latency_ms()
    print(json.dumps({"results": rep, "latency_ms": lat}, indent=1) if args.json else format_report(rep, lat))
    return 0


def _eval(args) -> int:
    from openmoo.evaluate import ALL_SPLITS, evaluate_many, parse_list
    from openmoo.reports import format_comparison, format_endings, format_table
    from openmoo.sim.skills import SKILLS

    if args.instructions:
        return _eval_instructions(args)
    if not args.policy:
        raise ValueError("--policy is required (or --instructions SET)")
    if args.limit is not None:
        raise ValueError("--limit goes with --instructions")
    args.episodes = 50 if args.episodes is None else args.episodes
    args.out = args.out or "results/eval"
    skills = parse_list(args.skills, tuple(SKILLS), "skill")
    splits = parse_list(args.splits, ALL_SPLITS + ("train",), "split")
    res = evaluate_many(args.policy, skills, splits, args.episodes, args.out, detector=args.detector, variant=args.variant,
                        workers=args.workers, seed=args.seed, videos=args.videos, resume=not args.no_resume, modality=args.modality,
                        ray=args.ray)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    for s in res.values():
        print(format_table(s, skills, splits) + "\n")
        if endings := format_endings(s, skills):
            print(endings + "\n")
    if len(res) > 1:
        print(format_comparison(res, splits))
    print(f"results: {args.out}")
    return 0


def _eval_instructions(args) -> int:
    from openmoo.eval_instructions import evaluate_instructions, format_report

    default = build_parser().parse_args(["eval"])  # flags of the skills x splits evaluation must keep their defaults
    kept = ("skills", "splits", "variant", "seed", "videos", "modality", "ray")
    given = [f"--{k}" for k in kept if getattr(args, k) != getattr(default, k)]
    if given or len(args.policy or ()) > 1:
        raise ValueError("--instructions runs one policy on its lines' own scenes and seeds: "
                         f"{', '.join(given) or 'a second --policy'} does not apply")
    out = args.out or "results/instructions"
    summary = evaluate_instructions(args.instructions, policy=(args.policy or ["moo"])[0], detector=args.detector,
                                    episodes=1 if args.episodes is None else args.episodes, workers=args.workers, out=out,
                                    limit=args.limit, resume=not args.no_resume)
    print(json.dumps(summary, indent=1) if args.json else format_report(summary) + f"\nresults: {out}")
    return 0


def _learning_curve(args) -> int:
    from openmoo.evaluate import ALL_SPLITS, learning_curve, parse_list
    from openmoo.sim.skills import SKILLS

    skills = parse_list(args.skills, tuple(SKILLS), "skill")
    splits = parse_list(args.splits, ALL_SPLITS, "split")
    curve = learning_curve(args.run, skills, splits, args.episodes, args.out, detector=args.detector, workers=args.workers, videos=0)
    out = args.out or f"{args.run}/curve"
    with open(f"{out}/curve.md") as f:
        print(f.read() + f"chart: {out}/curve.png")
    return 0 if curve["points"] else 1


def _ensemble(args) -> int:
    from openmoo.policy import load_named, policy_folder
    from openmoo.policy.ensemble import PolicyEnsemble, save_ensemble

    out = Path(args.out)
    sources = [str(policy_folder(p)) for p in args.policy]
    if len(args.policy) < 2:
        raise ValueError(f"--policy: an ensemble needs 2 or more policies, got {len(args.policy)}; repeat --policy")
    if any(out.resolve() == Path(s).resolve() for s in sources):
        raise ValueError(f"--out {out} is one of the members; write the ensemble to a new folder")
    if (out / "config.json").exists() and not args.overwrite:
        raise ValueError(f"--out {out} already holds a policy; choose another folder or pass --overwrite")
    members = [load_named(p) for p in args.policy]
    if any(isinstance(m, PolicyEnsemble) for m in members):
        raise ValueError("--policy: a member is itself an ensemble; list its members instead")
    save_ensemble(members, out, sources=args.policy)  # as the user named them: a shipped name or a folder
    print(f"{out}: an ensemble of {len(members)} {members[0].config.kind} policies ({', '.join(args.policy)}); "
          f"evaluate it with: moo eval --policy {out}")
    return 0


# ------------------------------------------------------------------------------ names, read from the registries
def _skills() -> str:
    from openmoo.sim.skills import SKILLS

    return ", ".join(SKILLS)


def _variants() -> str:
    from openmoo.sim.variants import VARIANTS

    return ", ".join(VARIANTS)


def _mixes() -> str:
    from openmoo.data.collect import MIXES

    return ", ".join(MIXES)


OWN_DETECTOR = "default: the one whose masks the policy trained on, as its checkpoint records"


def _detectors() -> str:
    from openmoo.detect import DETECTORS

    return ", ".join(DETECTORS)


def _modalities() -> tuple[str, ...]:
    from openmoo.episode import MODALITIES

    return MODALITIES


def _mask_sources() -> str:
    from openmoo.mask import NO_MASK

    return f"{_detectors()}, oracle (ground truth), {NO_MASK} (an all-zero mask)"


def _kinds() -> str:
    from openmoo.policy import POLICY_CLASSES

    return ", ".join(POLICY_CLASSES)


def _presets() -> str:
    from openmoo.policy import PRESETS

    return ", ".join(PRESETS)


def _shipped() -> str:
    from openmoo.policy import shipped_policies

    return ", ".join(shipped_policies())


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
    r.add_argument("instruction", type=non_empty("pick red soda can"),
                   help='a template ("pick red soda can") or free text ("hand me the red soda can please")')
    r.add_argument("--strict", action="store_true", help="accept only the five templates, no free-text reading")
    r.add_argument("--policy", default="moo", help=f"a shipped policy ({_shipped()}; default moo), a checkpoint folder, or expert")
    r.add_argument("--detector", help=f"mask source: {_mask_sources()}, or a miniowl weights folder ({OWN_DETECTOR})")
    r.add_argument("--seed", type=non_negative_int, default=0)
    r.add_argument("--scene-objects", nargs="+", metavar="OBJ", help="distractors to put in the scene")
    r.add_argument("--variant", default="default", help=f"scene variant: {_variants()}")
    r.add_argument("--video", metavar="PATH", help="write an .mp4 or .gif (and a .png of the first frame)")
    r.add_argument("--catalog", action="append", default=[], metavar="FILE")
    r.add_argument("--image-query", action="append", type=_image_query_file, metavar="PNG",
                   help="say which object with an exemplar crop instead of its description (once per instruction object, in order; "
                        "the instruction's names still build the scene and judge success)")
    r.add_argument("--click", action="append", type=pixel_point, metavar="X,Y",
                   help="say which object with a pixel of the first frame: the mask's dot itself, no detector (once per object, in order; "
                        "camera pixels, 0-127 for the shipped policies: the --video PNG is enlarged by its size / 128)")
    r.add_argument("--json", action="store_true")
    r.set_defaults(fn=_run)

    b = sub.add_parser("bench-expert", help="simulator speed and expert success table")
    b.add_argument("--episodes", type=int, default=100, help="episodes per skill x split")
    b.add_argument("--workers", type=int, default=1)
    b.add_argument("--skills", default="pick,move_near,knock_over,place_upright,place_into")
    b.add_argument("--splits", default="train,unseen_object,unseen_category")
    b.add_argument("--speed-steps", type=int, default=300)
    b.add_argument("--noise", type=float, default=0.0, metavar="M", help="execution noise per step away from objects (m)")
    b.add_argument("--noise-near", type=float, default=0.0, metavar="M", help="execution noise per step near objects and in contact (m)")
    b.add_argument("--descent-slope", type=float, default=3.0, metavar="S",
                   help="the expert's height above its goal per metre of horizontal error left")
    b.add_argument("--upright-yaw", default="nearest", metavar="nearest|top", help=_UPRIGHT_YAW_HELP)
    b.add_argument("--false-close", type=float, default=0.0, metavar="P", help=_FALSE_CLOSE_HELP)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=_bench_expert)

    c = sub.add_parser("collect", help="collect scripted-expert demonstrations (parallel, resumable)")
    c.add_argument("--out", required=True, metavar="DIR")
    c.add_argument("--skills", help=f"comma-separated skills: {_skills()}")
    c.add_argument("--split", default="train")
    c.add_argument("--mix", help=f"a preset instead of --skills/--split: {_mixes()} (paper: core objects in every skill, diverse in pick)")
    c.add_argument("--episodes", type=int, required=True)
    c.add_argument("--workers", type=int, default=1)
    c.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="run on Ray: an instance started here with --workers CPUs (no ADDRESS), or the cluster at ADDRESS "
                        "(auto, ray://HEAD:10001); needs the ray extra")
    c.add_argument("--seed", type=non_negative_int, default=0)
    c.add_argument("--noise", type=float, default=0.0, help="recovery noise (m) on executed actions, away from contact")
    c.add_argument("--noise-near", type=float, default=0.0, metavar="M",
                   help="the same noise near objects and in contact (DART-style recovery data; the expert still succeeds "
                        "with 0.003, about half its picks fail with 0.005)")
    c.add_argument("--descent-slope", type=float, default=3.0, metavar="S",
                   help="the expert's height above its goal per metre of horizontal error left, while approaching an "
                        "object and carrying one (a policy's height label near an object is this times its horizontal error)")
    c.add_argument("--upright-yaw", default="nearest", metavar="nearest|top", help=_UPRIGHT_YAW_HELP)
    c.add_argument("--false-close", type=float, default=0.0, metavar="P", help=_FALSE_CLOSE_HELP)
    c.add_argument("--keep-failures", action="store_true", help="also keep failed attempts, under DIR/failures")
    c.add_argument("--generated", type=non_negative_int, default=0, metavar="N",
                   help="with --split generated: the scenes' objects are N procedural objects (openmoo.catalog.procedural; "
                        "new shapes, colours and names beyond the catalog, for pick and move-near), other generated and core "
                        "objects the distractors")
    c.add_argument("--generated-kinds", default="", metavar="K1,K2", help=_GENERATED_KINDS_HELP)
    c.add_argument("--image-size", type=int, default=128)
    c.add_argument("--variant", default="default")
    c.set_defaults(fn=_collect)

    dg = sub.add_parser("dagger", help="one DAgger round: roll a policy out, label every visited state with the expert")
    dg.add_argument("--policy", required=True, metavar="NAME|DIR", help="the policy to roll out (a checkpoint folder or a shipped name)")
    dg.add_argument("--out", required=True, metavar="DIR", help="a new dataset folder for the relabelled rollouts")
    dg.add_argument("--episodes", type=int, required=True)
    dg.add_argument("--mix", default="paper", help=f"which scenes: {_mixes()} (default paper), or --skills/--split")
    dg.add_argument("--skills", help="comma-separated skills instead of --mix")
    dg.add_argument("--split", default="train")
    dg.add_argument("--generated", type=non_negative_int, default=0, metavar="N",
                    help="with --split generated: roll out in scenes of N procedural objects, as moo collect does")
    dg.add_argument("--generated-kinds", default="", metavar="K1,K2", help=_GENERATED_KINDS_HELP)
    dg.add_argument("--beta", type=float, default=0.0, help="share of steps the expert executes instead of the policy (beta-mixing)")
    dg.add_argument("--detector", help=f"the policy's mask source: {_mask_sources()} ({OWN_DETECTOR})")
    dg.add_argument("--upright-yaw", default="nearest", metavar="nearest|top",
                    help="the labelling expert's place-upright wrist yaw: the demonstrations' (moo collect --upright-yaw)")
    dg.add_argument("--workers", type=int, default=1)
    dg.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                    help="run on Ray: an instance started here with --workers CPUs (no ADDRESS), or the cluster at ADDRESS "
                         "(auto, ray://HEAD:10001); needs the ray extra")
    dg.add_argument("--seed", type=non_negative_int, default=500_000, help="rollout seeds (keep them apart from the demonstrations')")
    dg.set_defaults(fn=_dagger)

    from openmoo.data.lerobot import VIDEO_CODECS

    d = sub.add_parser("dataset", help="inspect a dataset (stats, show, check); export it as, or import it from, a LeRobot dataset")
    d.add_argument("action", choices=["stats", "show", "check", "export", "import"])
    d.add_argument("dir", help="the dataset (for import: the LeRobot dataset to read)")
    d.add_argument("--episode", type=int, default=0)
    d.add_argument("--out", help="video path for show (.gif or .mp4); the new folder for export and import")
    d.add_argument("--plot", help="chart path for stats (default DIR/stats.png)")
    d.add_argument("--format", default="lerobot", choices=["lerobot"], help="export/import format: LeRobotDataset v3.0")
    d.add_argument("--video", default="h264", choices=list(VIDEO_CODECS),
                   help="export: camera video encoding (h264: small, lossy; h264-lossless: exact frames, ~4x larger)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(fn=_dataset)

    from openmoo.train import __doc__ as train_doc
    from openmoo.train import add_arguments

    t = sub.add_parser("train", help="behaviour cloning of a MOO / RT-1 / VIMA-like policy (torchrun for DDP)",
                       description=train_doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(t)
    t.set_defaults(fn=_train)

    from openmoo.pretrain import __doc__ as pretrain_doc
    from openmoo.pretrain import add_arguments as pretrain_arguments

    pe = sub.add_parser("pretrain-encoder", help="pretrain a policy's image encoder on simulator renders (then moo train --init-encoder)",
                        description=pretrain_doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    pretrain_arguments(pe)
    pe.set_defaults(fn=_pretrain_encoder)

    bp = sub.add_parser("bench-policy", help="parameters, FLOPs, latency per control step, training samples/s")
    bp.add_argument("--presets", default="moo-cpu,moo-2m,moo-10m,moo-111m", help=f"comma-separated presets: {_presets()}; none: only the --policy rows")
    bp.add_argument("--kinds", default="moo", help=f"comma-separated policy kinds: {_kinds()}")
    bp.add_argument("--policy", action="append", metavar="NAME|DIR",
                    help=f"also time a trained policy as saved: a shipped one ({_shipped()}) or a checkpoint folder (ensembles too); repeat")
    bp.add_argument("--json", action="store_true")
    bp.set_defaults(fn=_bench_policy)

    from openmoo.detect.training.train import add_arguments as detector_arguments

    td = sub.add_parser("train-detector", help="train the embedded miniowl detector on rendered scenes")
    detector_arguments(td)
    td.set_defaults(fn=_train_detector)

    ev = sub.add_parser("eval", help="closed-loop success per skill x split, tables, chart, videos (parallel, resumable)")
    ev.add_argument("--policy", action="append", metavar="NAME|DIR",
                    help=f"a shipped policy ({_shipped()}), a checkpoint folder, or expert; repeat to compare "
                         "(--instructions: one, default moo)")
    ev.add_argument("--instructions", metavar="SET|TSV",
                    help="instead of skills x splits: free-form instructions in closed loop against an unambiguous control, the "
                         "held-out sets (free-form) or a file of 'free text<TAB>expected' lines (openmoo/eval_instructions.py)")
    ev.add_argument("--limit", type=positive_int, metavar="K", help="with --instructions: the first K lines of each file")
    ev.add_argument("--skills", default="all", help=f"comma-separated skills or all: {_skills()}")
    ev.add_argument("--splits", default="seen,unseen_object,unseen_category")
    ev.add_argument("--episodes", type=int, help="episodes per skill x split (default 50); with --instructions, per line "
                                                  "(default 1)")
    ev.add_argument("--workers", type=int, default=1)
    ev.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                    help="run on Ray: an instance started here with --workers CPUs (no ADDRESS), or the cluster at ADDRESS "
                         "(auto, ray://HEAD:10001); needs the ray extra")
    ev.add_argument("--detector", help=f"mask source: {_mask_sources()}, or a miniowl weights folder ({OWN_DETECTOR})")
    ev.add_argument("--variant", default="default", help=f"robustness variant: {_variants()}")
    ev.add_argument("--seed", type=non_negative_int, default=2_000_000, help="first evaluation seed (collection seeds start at 0)")
    ev.add_argument("--videos", type=int, default=1, help="videos of successes and of failures per cell and worker")
    ev.add_argument("--out", metavar="DIR", help="default results/eval (--instructions: results/instructions)")
    ev.add_argument("--no-resume", action="store_true", help="start over instead of continuing an interrupted run in --out")
    ev.add_argument("--modality", default="text", choices=_modalities(),
                    help="how each episode names its objects: text (the instruction's descriptions, default), image (an exemplar "
                         "crop of each object from another scene, to the detector), click (the centre of its ground-truth box: the dot), "
                         "pointing (a person's pointing gesture in a picture before the episode, resolved from its pixels)")
    ev.add_argument("--json", action="store_true")
    ev.set_defaults(fn=_eval)

    lc = sub.add_parser("learning-curve", help="closed-loop success of every kept checkpoint of a run against training minutes")
    lc.add_argument("run", metavar="RUN", help="a `moo train --keep-every N` output folder")
    lc.add_argument("--skills", default="pick")
    lc.add_argument("--splits", default="seen")
    lc.add_argument("--episodes", type=int, default=20)
    lc.add_argument("--workers", type=int, default=1)
    lc.add_argument("--detector", help=f"mask source ({OWN_DETECTOR})")
    lc.add_argument("--out", metavar="DIR", help="default RUN/curve")
    lc.set_defaults(fn=_learning_curve)

    en = sub.add_parser("ensemble", help="combine trained policies of one architecture into one that averages their probabilities")
    en.add_argument("--policy", action="append", required=True, metavar="NAME|DIR",
                    help=f"a member: a shipped policy ({_shipped()}) or a checkpoint folder; repeat, 2 or more")
    en.add_argument("--out", required=True, metavar="DIR", help="the ensemble's weights folder (moo eval --policy DIR)")
    en.add_argument("--overwrite", action="store_true", help="replace a policy already in --out")
    en.set_defaults(fn=_ensemble)

    dt = sub.add_parser("detect", help="detect described objects in an image; draw boxes and mask dots")
    dt.add_argument("image")
    dt.add_argument("descriptions", nargs="+", type=non_empty("red soda can"), help='e.g. "red soda can" "blue plastic bowl"')
    dt.add_argument("--detector", default="miniowl", help=f"backend: {_detectors()}")
    dt.add_argument("--weights", help="weights folder (miniowl) or model id/folder (owlvit, owlv2)")
    dt.add_argument("--out", help="PNG to write (default detections.png)")
    dt.set_defaults(fn=_detect)

    bdt = sub.add_parser("bench-detector", help="detector hit rates by query type and split, rejection, latency")
    bdt.add_argument("--scenes", type=int, default=500)
    bdt.add_argument("--detectors", default="miniowl", help=f"comma-separated backends ({_detectors()}) or miniowl weights folders")
    bdt.add_argument("--no-owlvit-timing", action="store_true")
    bdt.add_argument("--sweep", metavar="T1,T2,...", help="instead: hit/rejection rates per score threshold (logits) on calibration scenes")
    bdt.add_argument("--catalog", action="append", default=[], metavar="FILE",
                     help="a user catalog file whose objects get rows of their own ('user catalog objects'; repeatable)")
    bdt.add_argument("--sweep-references", type=non_negative_int, default=0, metavar="N",
                     help="with --sweep: z-score each query against N reference scenes first (per-query calibration; 0: off)")
    bdt.add_argument("--json", action="store_true")
    bdt.set_defaults(fn=_bench_detector)

    sv = sub.add_parser("serve", help="the web app: choose a scene, say which object (text, click, image), run a policy, watch it")
    sv.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    sv.add_argument("--port", type=_port, default=8765, help="default 8765")
    sv.add_argument("--workdir", metavar="DIR", help="where the app writes scenes and runs (default a temporary folder, removed on exit)")
    sv.set_defaults(fn=_serve)

    bd = sub.add_parser("bench-dataset", help="collection speed (1 and 2 workers), bytes/episode, reader windows/s")
    bd.add_argument("--episodes", type=int, default=40)
    bd.add_argument("--workers", default="1,2")
    bd.add_argument("--windows", type=int, default=500)
    bd.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                    help="instead: the same plan on local workers and on Ray actors (the last --workers count each; "
                         "no ADDRESS: a Ray instance started here)")
    bd.add_argument("--json", action="store_true")
    bd.set_defaults(fn=_bench_dataset)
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
