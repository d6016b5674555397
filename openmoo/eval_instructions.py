"""Closed-loop evaluation of free-form instructions: `moo eval --instructions SET`.

    moo eval --instructions free-form --workers 2 --out results/instructions          # the held-out sets, moo + miniowl
    moo eval --instructions free-form --limit 3 --workers 1 --out /tmp/evi-smoke      # the first 3 lines of each file
    moo eval --instructions my_phrasings.tsv --policy rt1 --episodes 3 --out results/mine

    from openmoo.eval_instructions import evaluate_instructions
    summary = evaluate_instructions("free-form", policy="moo", episodes=1, out="results/instructions")

SET is ``free-form`` (the project's held-out phrasings, ``FREE_FORM``: tests/data/freeform_heldout6.tsv,
and tests/data/spatial_heldout2.tsv, the rounds it was never tuned on) or a TSV file of ``free text<TAB>expected`` lines
(``#`` comments), expected being the canonical instruction ("pick red soda can"), REFUSE, or for a
spatial reference the parser's described form ("pick soda can (the one on the left)", "move apple
(the second one from the left) near blue bowl", "pick soda can (the one between the bowl and the mug)").

Each line that names an action is run ``episodes`` times, seed ``seed + FILE_STRIDE * file + 1000 *
line number + k``, and every time in one scene built from the EXPECTED column (a misparse cannot change
the scene): a plain line's scene is `moo run`'s (:func:`openmoo.run.scene_options`), a spatial line's
is :func:`openmoo.spatial_scenes.build`'s, where the reference means instruction object 0 and
objects of its category stand around it. Two arms run in that scene:

``free-form``    what the parser made of the free text, exactly as `moo run` would run it (a noun
                 that names one catalog category replaced by it, openmoo.catalog_nouns): a plain
                 reading through the scene's own descriptions, a spatial one as
                 :class:`~openmoo.episode.SpatialQuery` (the boxes of the bare description and of
                 the catalog names it matches, the resolver chooses). A refusal, or a reading that differs from the expected one (skill,
                 objects or references), is a failed episode that is not run ("refused: ...",
                 "misparsed: ...").
``unambiguous``  the control: the scene's own canonical instruction, i.e. every object by its full
                 catalog name and no reference ("pick red soda can"): what a user could say if the
                 names told the objects apart. For a plain line that is the expected instruction, so
                 there the two arms differ only where the parse is wrong.

REFUSE lines, and spatial lines whose reference no scene is built for yet (biggest, smallest, the
other: ``SCENE_KINDS``), are parse checks only. The report gives, per skill and per reference kind,
parse accuracy, each arm's success with Wilson 95 % intervals and the gap (control minus free-form)
in points; issue 15's target is a gap of at most ``TARGET_GAP`` points.

Output folder (``out``):
    instructions.json  the settings; a rerun with the same ones continues, other ones are refused
    records.jsonl      one line per episode and arm (resuming skips these)
    results.json       the tables' numbers, every parse error, and what produced them
    report.md          the tables (what `moo eval --instructions` prints)
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import openmoo
from openmoo.catalog import CatalogError, load_catalog
from openmoo.catalog_nouns import nouns_of
from openmoo.evaluate import weights_key, code_version, describe_policy
from openmoo.episode import policy_detector
from openmoo.freeform import REFERENCE_KINDS, Understood, read_described, same_reading, understand
from openmoo.instruction import InstructionError
from openmoo.parallel import each
from openmoo.reports import wilson

INSTRUCTIONS_SEED = 7_000_000  # apart from collection, bench (1M, 3M, 6M), evaluation (2M), exemplar (4M) and gesture (5M) seeds
LINE_STRIDE = 1_000  # seeds per line: at most this many episodes
FILE_STRIDE = 1_000_000  # seeds per file: line numbers below FILE_STRIDE / LINE_STRIDE
FREE_FORM = ("tests/data/freeform_heldout6.tsv", "tests/data/spatial_heldout2.tsv")  # the held-out rounds the parser was never tuned on
SETS = {"free-form": FREE_FORM}
ARMS = ("free-form", "unambiguous")
# The reference kinds openmoo.spatial_scenes.truth can check a layout for; the others have no scene yet.
SCENE_KINDS = ("left", "right", "front", "back", "near", "far", "between")
TARGET_GAP = 10.0  # points: issue 15's target for the control's lead over free-form
RESULTS_VERSION = 1


# ------------------------------------------------------------------------------ the lines
@dataclass(frozen=True)
class Line:
    """One line of a phrasings file, with what is expected of it and what the parser read."""

    file: str  # as given (or relative to the repository, for a named set)
    number: int  # 1-based line number in the file
    text: str
    expected: str
    want: Understood | None  # None: REFUSE
    got: Understood | None = None  # the parser's reading, in the catalog's nouns; None: refused (why)
    why: str = ""
    nouns: tuple[tuple[str, str], ...] = ()  # (as said, catalog category) for each description the map replaced

    @property
    def spatial(self) -> bool:
        return self.want is not None and any(self.want.references)

    @property
    def runnable(self) -> bool:
        return self.want is not None and all(r is None or r.kind in SCENE_KINDS for r in self.want.references)

    @property
    def parse(self) -> str:
        """right, wrong or refused (a REFUSE line is right when refused)."""
        if self.got is None:
            return "right" if self.want is None else "refused"
        if self.want is not None and same_reading(self.got, self.want):
            return "right"
        return "wrong"

    @property
    def reference(self) -> str | None:
        """The line's reference kind for the report: left, left2 (the second from the left), near, ..."""
        r = next((r for r in self.want.references if r is not None), None) if self.want is not None else None
        return None if r is None else r.kind + (str(r.ordinal) if r.ordinal > 1 else "")

    def key(self) -> tuple:
        return self.file, self.number, self.text, self.expected


def instruction_files(instructions: str) -> list[tuple[str, Path]]:
    """(name shown, path) of each file of a set name or a TSV path; the set's missing later files are skipped."""
    if instructions in SETS:
        root = Path(openmoo.__file__).resolve().parent.parent
        files = [(p, root / p) for p in SETS[instructions]]
        if not files[0][1].exists():
            raise ValueError(f"--instructions {instructions}: {files[0][1]} is missing (the sets live in the repository's "
                             "tests/data)")
        return [(name, path) for name, path in files if path.exists()]
    path = Path(instructions)
    if not path.is_file():
        raise ValueError(f"--instructions {instructions!r}: no such file, and not a set name ({', '.join(SETS)})")
    return [(instructions, path)]


def read_lines(name: str, path: Path, limit: int | None = None) -> list[Line]:
    """A phrasings file's lines (the first ``limit``), every expected column read and checked against
    the catalog; a malformed line raises ValueError naming ``name:line``."""
    catalog = load_catalog()
    out: list[Line] = []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{name}: unreadable ({e})") from None
    for n, raw in enumerate(text.splitlines(), 1):
        if not raw.strip() or raw.startswith("#"):
            continue
        if limit is not None and len(out) >= limit:
            break
        if n >= FILE_STRIDE // LINE_STRIDE:
            raise ValueError(f"{name}:{n}: files of up to {FILE_STRIDE // LINE_STRIDE - 1} lines (each line has its own seeds)")
        free, tab, expected = raw.partition("\t")
        if not tab or "\t" in expected or not free.strip() or not expected.strip():
            raise ValueError(f"{name}:{n}: expected 'free text<TAB>expected instruction' (or REFUSE), got {raw!r}")
        expected = expected.strip()
        want = None
        if expected != "REFUSE":
            try:
                want = read_described(expected)
                check_scene(want, catalog)
            except (InstructionError, CatalogError, ValueError) as e:
                raise ValueError(f"{name}:{n}: expected {expected!r}: {e}") from None
        out.append(Line(name, n, free, expected, want))
    return out


def check_scene(want: Understood, catalog) -> None:
    """CatalogError unless the expected instruction's scene can be built: its objects in the catalog,
    each able to take its role (for a reference, some object matching its description, and its anchors)."""
    from openmoo.sim.skills import get_skill
    from openmoo.spatial_scenes import scene_objects

    if any(want.references):
        if all(r is None or r.kind in SCENE_KINDS for r in want.references):
            scene_objects(want.skill, want.objects, want.references, catalog, np.random.default_rng(0))
        return
    from openmoo.run import scene_options

    scene_options(want.instruction, catalog)
    for name, role in zip(want.objects, get_skill(want.skill).roles):
        catalog.require_role(catalog.get(name), want.skill, role)


def read_free_text(lines: list[Line], progress: bool = True) -> list[Line]:
    """Each line with the parser's reading of its free text (or why it refused), its nouns mapped to
    the catalog's categories as `moo run` maps them (openmoo.catalog_nouns)."""
    from dataclasses import replace

    from tqdm import tqdm

    nouns = nouns_of(load_catalog())
    out = []
    for line in tqdm(lines, desc="parse", unit="line", disable=not progress):
        try:
            reading = nouns.apply(understand(line.text))
            out.append(replace(line, got=reading.understood, nouns=reading.nouns))
        except InstructionError as e:
            why = str(e).split(". Rephrase")[0].split("free text: ", 1)[-1]
            out.append(replace(line, why=why))
    return out


# ------------------------------------------------------------------------------ workers
@dataclass(frozen=True)
class Job:
    line: Line
    k: int  # episode index within the line
    seed: int
    arms: tuple[str, ...]  # the arms still to run (all of ARMS, except on resume)


class _Told:
    """The query source of the arm being run: set before each episode; None is the scene's own descriptions."""

    queries: list | None = None

    def __call__(self, env, obs) -> list:
        from openmoo.episode import text_queries

        return text_queries(env, obs) if self.queries is None else list(self.queries)


class _FirstPositions:
    """``on_step``: every object's table position in the first frame (to show both arms had one scene)."""

    positions: list | None = None

    def __call__(self, env, obs, step) -> None:
        if self.positions is None:
            self.positions = [[round(float(v), 4) for v in env.world.obj(i).pos] for i in range(len(env.episode.objects))]


_STATE: dict = {}


def _init_worker(policy: str, detector: str, threads: int) -> None:
    os.environ.setdefault("LP_NUM_THREADS", "1")
    from openmoo.episode import make_agent
    from openmoo.mask import NO_MASK

    if threads and policy != "expert":
        import torch

        torch.set_num_threads(threads)
    _STATE.clear()
    told = _Told()
    agent = make_agent(policy, detector, None if detector == NO_MASK else told)
    _STATE.update(agent=agent, told=told, envs={}, catalog=load_catalog())


def _env(skill: str, split: str, make):
    envs = _STATE["envs"]
    if (skill, split) not in envs:
        envs[(skill, split)] = make()
    return envs[(skill, split)]


def _scene(want: Understood, seed: int):
    """(env, episode seed, reset options) of the expected instruction's scene, as `moo run` builds it."""
    from openmoo.run import scene_env, scene_options, scene_split
    from openmoo.sim.env import TabletopEnv
    from openmoo.spatial_scenes import build

    catalog, size = _STATE["catalog"], _STATE["agent"].image_size
    if not any(want.references):
        env = _env(want.skill, scene_split(want.instruction, catalog), lambda: scene_env(want.instruction, catalog, image_size=size))
        return env, seed, scene_options(want.instruction, catalog)
    env = _env(want.skill, "train", lambda: TabletopEnv(skill=want.skill, split="train", catalog=catalog, image_size=size))
    episode_seed, options, _ = build(env, want.skill, want.objects, want.references, seed)
    return env, episode_seed, options


def _free_form_queries(got: Understood, catalog=None) -> list | None:
    """What `moo run` tells the detector for this reading (None: the scene's descriptions): a spatial
    reading with the catalog names of its descriptions (openmoo.spatial_scenes.spatial_query; none
    where ``catalog`` is None)."""
    from openmoo.spatial_scenes import spatial_query

    if not any(got.references):
        return None
    return [d if r is None else spatial_query(catalog, d, r) for d, r in zip(got.objects, got.references)]


def _run_job(job: Job) -> list[dict]:
    from openmoo.episode import run_episode

    line, agent = job.line, _STATE["agent"]
    base = {"file": line.file, "line": line.number, "text": line.text, "expected": line.expected,
            "kind": "spatial" if line.spatial else "plain", "reference": line.reference, "skill": line.want.skill, "k": job.k,
            "seed": job.seed, "parse": line.parse,
            "understood": None if line.got is None else line.got.described, "nouns": dict(line.nouns)}
    try:
        env, episode_seed, options = _scene(line.want, job.seed)
    except RuntimeError as e:  # no layout where the reference is clear
        return [base | {"arm": arm, "scene": False, "ran": False, "success": False, "reason": f"no scene: {e}"}
                for arm in job.arms]
    recs = []
    for arm in job.arms:
        rec = base | {"arm": arm, "scene": True, "episode_seed": episode_seed}
        if arm == "free-form" and line.parse != "right":
            why = f"refused: {line.why}" if line.got is None else f"misparsed: {line.got.described}"
            recs.append(rec | {"ran": False, "told": line.text, "success": False, "reason": why})
            continue
        _STATE["told"].queries = _free_form_queries(line.got, _STATE["catalog"]) if arm == "free-form" else None
        first = _FirstPositions()
        t0 = time.perf_counter()
        r = run_episode(env, agent, episode_seed, options, on_step=first)
        told = line.got.described if arm == "free-form" else r.instruction
        ids = [o["id"] for o in r.objects]
        recs.append(rec | {
            "ran": True, "told": told, "instruction": r.instruction, "targets": r.targets,
            "queries": r.grounding.queries if r.grounding.boxes is not None else [],
            # the control's names tell the target apart only where the scene holds no copy of it
            "names_unique": all(ids.count(t) == 1 for t in r.targets),
            "success": r.success, "reason": r.reason, "steps": r.steps, "not_found": r.not_found,
            "objects": ids, "first_positions": first.positions, "seconds": round(time.perf_counter() - t0, 3),
        })
    return recs


# ------------------------------------------------------------------------------ the evaluation
def evaluate_instructions(
    instructions: str,
    policy: str = "moo",
    detector: str | None = None,
    episodes: int = 1,
    workers: int = 1,
    out: str | Path | None = None,
    limit: int | None = None,
    seed: int = INSTRUCTIONS_SEED,
    resume: bool = True,
    progress: bool = True,
    threads: int = 1,
) -> dict:
    """Both arms on every runnable line of ``instructions`` (a set name or a TSV path; see the module
    docstring) for ``episodes`` seeds each; ``limit``: the first that many lines of each file. Returns
    the summary; with ``out``, records go to ``out/records.jsonl`` as they finish and a rerun continues."""
    from tqdm import tqdm

    if not 1 <= episodes <= LINE_STRIDE:
        raise ValueError(f"episodes must be 1-{LINE_STRIDE} per line, got {episodes}")
    if limit is not None and limit < 1:
        raise ValueError(f"limit must be >= 1, got {limit}")
    files = instruction_files(instructions)
    lines = [line for name, path in files for line in read_lines(name, path, limit)]  # a bad line fails here, before anything
    described = describe_policy(policy)
    detector = policy_detector(policy, detector)  # none named: the masks it trained on
    spatial = next((ln for ln in lines if ln.spatial and ln.runnable), None)
    if detector == "oracle" and described["reads_mask"] and spatial is not None:
        raise ValueError(f"{spatial.file}:{spatial.number}: a spatial reference needs every box of a description from a learned "
                         "detector (e.g. miniowl); the oracle gives one per object")
    settings = {"instructions": instructions, "policy": policy, "weights": weights_key(policy), "detector": detector, "seed": seed}
    records, log = _open_records(out, settings, resume)
    lines = read_free_text(lines, progress)
    wanted = {line.key() + (k, arm) for line in lines if line.runnable for k in range(episodes) for arm in ARMS}
    records = [r for r in records if _key(r) in wanted]
    jobs = plan(lines, episodes, seed, [name for name, _ in files], done={_key(r) for r in records})
    bar = tqdm(total=len(wanted), initial=len(records), desc=f"eval {policy} on {instructions}", unit="ep", disable=not progress)

    def take(recs: list[dict]) -> None:
        for rec in recs:
            records.append(rec)
            if log:
                log.write(json.dumps(rec) + "\n")
        if log:
            log.flush()
        bar.update(len(recs))
        bar.set_postfix({arm: f"{_rate(records, arm):.0%}" for arm in ARMS})

    try:
        for recs in each(_run_job, jobs, workers, _init_worker, (policy, detector, threads),
                         label=lambda job: f"{job.line.file}:{job.line.number} episode {job.k}"):
            take(recs)
    finally:
        bar.close()
        if log:
            log.close()
    summary = summarize(lines, records) | {
        "format_version": RESULTS_VERSION,
        "settings": settings | {"episodes_per_line": episodes, "limit": limit, "files": [name for name, _ in files]},
        "policy": described,
        "code_version": code_version(),
    }
    if out is not None:
        out = Path(out)
        (out / "results.json").write_text(json.dumps(summary, indent=1))
        (out / "report.md").write_text(format_report(summary) + "\n")
    return summary


def plan(lines: list[Line], episodes: int, seed: int, files: list[str], done: set = frozenset()) -> list[Job]:
    """The jobs for every runnable line's ``episodes`` episodes, episode 0 of every line first, each
    with the arms not ``done`` (keys of records already written); seeds from the file's position in
    ``files``, the line number and the episode index."""
    jobs = []
    for k in range(episodes):
        for line in lines:
            arms = tuple(a for a in ARMS if line.key() + (k, a) not in done)
            if line.runnable and arms:
                jobs.append(Job(line, k, seed + FILE_STRIDE * files.index(line.file) + LINE_STRIDE * line.number + k, arms))
    return jobs


def _key(r: dict) -> tuple:
    return r["file"], r["line"], r["text"], r["expected"], r["k"], r["arm"]


def _rate(records: list[dict], arm: str) -> float:
    rs = [r["success"] for r in records if r["arm"] == arm and r["scene"]]
    return float(np.mean(rs)) if rs else 0.0


def _open_records(out, settings: dict, resume: bool):
    """(records already there, the log to append to) of ``out``; other settings there are refused."""
    if out is None:
        return [], None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings_path, log_path = out / "instructions.json", out / "records.jsonl"
    if settings_path.exists() and resume:
        try:
            old = json.loads(settings_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"{settings_path}: unreadable ({e}); use another --out, or --no-resume to start over") from None
        if old != settings:
            diff = ", ".join(f"{k} {old.get(k)!r} now {v!r}" for k, v in settings.items() if old.get(k) != v)
            raise ValueError(f"{out} holds an evaluation made with other settings ({diff}): its episodes cannot be mixed "
                             "with these; use another --out, or --no-resume to start over")
    elif log_path.exists():
        log_path.unlink()
    settings_path.write_text(json.dumps(settings, indent=1))
    records = []
    if log_path.exists():
        rows = log_path.read_text().splitlines()
        for n, row in enumerate(rows, 1):
            try:
                records.append(json.loads(row))
            except json.JSONDecodeError:
                if n < len(rows):
                    raise ValueError(f"{log_path}:{n}: not a record; use another --out, or --no-resume to start over") from None
                # the last line of a killed run, half written: dropped, and run again
                log_path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return records, open(log_path, "a")


# ------------------------------------------------------------------------------ the report
def _arm(records: list[dict], arm: str) -> dict:
    rs = [r for r in records if r["arm"] == arm]
    k = sum(r["success"] for r in rs)
    return {"success": k, "episodes": len(rs), "rate": k / len(rs) if rs else 0.0, "ci95": list(wilson(k, len(rs)))}


def _row(lines: list[Line], records: list[dict]) -> dict:
    keys = {line.key() for line in lines}
    recs = [r for r in records if r["scene"] and (r["file"], r["line"], r["text"], r["expected"]) in keys]
    arms = {arm: _arm(recs, arm) for arm in ARMS}
    return {"lines": len(lines), "parsed_right": sum(line.parse == "right" for line in lines), "free_form": arms["free-form"],
            "unambiguous": arms["unambiguous"], "gap_points": 100 * (arms["unambiguous"]["rate"] - arms["free-form"]["rate"])}


def summarize(lines: list[Line], records: list[dict]) -> dict:
    """The report's numbers: rows per skill, per line kind and reference kind, and over all runnable lines."""
    from openmoo.sim.skills import SKILLS

    run = [line for line in lines if line.runnable]
    spatial = [line for line in run if line.spatial]
    kinds = sorted({line.reference for line in spatial}, key=lambda k: (REFERENCE_KINDS.index(k.rstrip("12345")), k))
    refuse = [line for line in lines if line.want is None]
    by_key = {}
    for r in records:
        by_key.setdefault((r["file"], r["line"], r["k"]), {})[r["arm"]] = r
    # a plain line read right gives both arms the same instruction in the same scene: they must agree
    disagree = sum(1 for pair in by_key.values() if len(pair) == 2 and pair["free-form"]["kind"] == "plain"
                   and pair["free-form"]["ran"] and pair["free-form"]["success"] != pair["unambiguous"]["success"])
    return {
        "all": _row(run, records),
        "skills": {s: _row(of, records) for s in SKILLS if (of := [ln for ln in run if ln.want.skill == s])},
        "kinds": {"plain": _row([ln for ln in run if not ln.spatial], records), "spatial": _row(spatial, records)} if spatial
        else {},
        "references": {k: _row([ln for ln in spatial if ln.reference == k], records) for k in kinds},
        "refuse": {"lines": len(refuse), "refused": sum(line.parse == "right" for line in refuse)},
        "parse_only": [{"file": ln.file, "line": ln.number, "expected": ln.expected} for ln in lines
                       if ln.want is not None and not ln.runnable],
        "parse_errors": [{"file": ln.file, "line": ln.number, "text": ln.text, "expected": ln.expected, "parse": ln.parse,
                          "got": ln.why if ln.got is None else ln.got.described} for ln in lines if ln.parse != "right"],
        "no_scene": sum(1 for r in records if not r["scene"] and r["arm"] == ARMS[1]),
        "names_not_unique": sum(1 for r in records if r["arm"] == "unambiguous" and r.get("ran") and not r["names_unique"]),
        "plain_arms_disagree": disagree,
        "parse": {"lines": len(lines), "right": sum(line.parse == "right" for line in lines)},
    }


def _pct(c: dict) -> str:
    lo, hi = c["ci95"]
    return f"{100 * c['rate']:.0f} % ({c['success']}/{c['episodes']}, {100 * lo:.0f}-{100 * hi:.0f})" if c["episodes"] else "-"


def _table(title: str, rows: dict[str, dict]) -> list[str]:
    lines = [f"| {title} | lines | parsed right | free-form | unambiguous | gap (points) |", "|---|---|---|---|---|---|"]
    for name, r in rows.items():
        gap = f"{r['gap_points']:+.0f}" if r["free_form"]["episodes"] else "-"
        arms = f"{_pct(r['free_form'])} | {_pct(r['unambiguous'])}"
        lines.append(f"| {name} | {r['lines']} | {r['parsed_right']}/{r['lines']} | {arms} | {gap} |")
    return lines


def _short(why: str) -> str:
    """A refusal's reason without the parser's examples and its account of what it read (both in results.json)."""
    return why.split(" (e.g. ")[0].split(". Understood:")[0]


def format_report(s: dict) -> str:
    """Markdown: per skill, per line and reference kind; the target; the parse errors."""
    p, st = s["policy"], s["settings"]
    det = "no detector" if p["policy"] == "expert" else f"detector `{st['detector']}`"
    n = st["episodes_per_line"]
    out = [f"**{p['policy']}** ({p['kind']}), {det}, free-form instructions `{st['instructions']}` "
           f"({', '.join(st['files'])}{', first ' + str(st['limit']) + ' lines of each' if st['limit'] else ''}), "
           f"{n} episode{'s' * (n > 1)} per line, seeds from {st['seed']:,}, openmoo {s['code_version']}", ""]
    out += _table("skill", s["skills"] | {"**all**": s["all"]})
    if s["kinds"]:
        out += [""] + _table("line kind", s["kinds"] | {f"spatial: {k}": r for k, r in s["references"].items()})
    a = s["all"]
    if a["free_form"]["episodes"]:
        met = "met" if a["gap_points"] <= TARGET_GAP else "not met"
        out += ["", f"Target (issue 15): free-form within {TARGET_GAP:.0f} points of the unambiguous control: {met} "
                    f"(gap {a['gap_points']:+.0f} points over {a['free_form']['episodes']} episodes per arm; see the intervals)."]
    if p["policy"] == "expert":
        out.append("The expert reads privileged state, not the instruction: its arms differ only where the parse is wrong.")
    elif not p.get("reads_mask"):
        out.append(f"{p['policy']} reads the full instruction and no mask: the episode's canonical instruction reaches it in "
                   "both arms (openmoo.episode.PolicyAgent), so its arms differ only where the parse is wrong.")
    r = s["refuse"]
    notes = [f"parsed right: {s['parse']['right']}/{s['parse']['lines']} lines"]
    if r["lines"]:
        notes.append(f"REFUSE lines refused: {r['refused']}/{r['lines']}")
    if s["parse_only"]:
        notes.append(f"{len(s['parse_only'])} spatial line(s) checked for their parse only (no scene for their reference yet)")
    if s["no_scene"]:
        notes.append(f"{s['no_scene']} episode(s) with no scene (no layout where the reference is clear)")
    if s["names_not_unique"]:
        notes.append(f"{s['names_not_unique']} control episode(s) whose scene holds a copy of the target (its name does not tell "
                     "it apart)")
    if s["plain_arms_disagree"]:
        notes.append(f"{s['plain_arms_disagree']} plain line(s) read right whose arms disagree (the same episode twice: not "
                     "deterministic)")
    out += ["", "; ".join(notes) + "."]
    if s["parse_errors"]:
        out += ["", "Parse errors:"]
        for e in s["parse_errors"]:
            got = f"refused ({_short(e['got'])})" if e["parse"] == "refused" else f"read as {e['got']!r}"
            out.append(f"- {e['file']}:{e['line']} {e['text']!r}: {got}, expected {e['expected']!r}")
    return "\n".join(out)


__all__ = ["ARMS", "FREE_FORM", "INSTRUCTIONS_SEED", "SCENE_KINDS", "Job", "Line", "evaluate_instructions", 
           "format_report", "instruction_files", "plan", "read_lines", "reference", "summarize"]
