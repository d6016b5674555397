"""`moo eval --instructions`: free-form instructions in closed loop against the unambiguous control
(openmoo/eval_instructions.py). The expected column's reading, malformed files, the two arms in one
scene, seeds, resume and the command line, on tests/data/instructions_tiny.tsv with the scripted
expert (fast); one spatial line with the shipped MOO policy and miniowl (the free-form arm's spatial query)."""

import json
import re
import shutil
from pathlib import Path

import pytest

from openmoo import eval_instructions as ei
from openmoo.catalog import load_catalog
from openmoo.freeform import REFERENCE_KINDS, Reference, read_described, read_reference
from openmoo.spatial_scenes import matching

TINY = str(Path(__file__).parent / "data" / "instructions_tiny.tsv")
PLAIN, MISPARSED, SPATIAL, REFUSE = 4, 5, 6, 7  # the tiny file's line numbers


# ------------------------------------------------------------------ the expected column
@pytest.mark.parametrize("ref", [Reference(k) for k in REFERENCE_KINDS if k not in ("near", "far", "between")]
                         + [Reference("left", 2), Reference("biggest", 3), Reference("near", 1, ("bowl",)),
                            Reference("far", 1, ("white mug",)), Reference("between", 1, ("bowl", "cereal box"))], ids=str)
def test_reference_is_the_inverse_of_its_phrase(ref):
    assert read_reference(ref.phrase) == ref


def test_expected_column_reads_as_the_parser_describes():
    u = read_described("move apple (the second one from the left) near blue bowl")
    assert (u.skill, u.objects, u.references) == ("move_near", ("apple", "blue bowl"), (Reference("left", 2), None))
    u = read_described("pick soda can (the one between the bowl and the mug)")
    assert u.references == (Reference("between", 1, ("bowl", "mug")),) and u.described == "pick soda can (the one between the bowl and the mug)"
    u = read_described("pick red soda can")
    assert (u.skill, u.objects, u.references) == ("pick", ("red soda can",), (None,))


BAD = [
    ("pick red soda can", "expected 'free text<TAB>expected instruction'"),  # no tab
    ("grab it\tpick red soda can\tpick", "expected 'free text<TAB>expected instruction'"),  # two
    ("grab it\t", "expected 'free text<TAB>expected instruction'"),
    ("fly the can\tfly red soda can", "expected 'fly red soda can': instruction 'fly red soda can' matches none of the templates"),
    ("grab it\tpick purple unicorn", "unknown object 'purple unicorn'"),
    ("grab it\tpick soda can (the one to the left)", r"\(the one to the left\) is not a reference as the parser writes it"),
    ("grab it\tpick unicorn (the one on the left)", "unknown object 'unicorn'"),
    ("grab it\tplace red apple into red soda can", "'red soda can' cannot be the container of place_into"),
]


@pytest.mark.parametrize("row, why", BAD, ids=[b[0][:24] for b in BAD])
def test_malformed_file_names_the_file_and_line(tmp_path, row, why):
    path = tmp_path / "bad.tsv"
    path.write_text("# a comment\n\npick up the red soda can\tpick red soda can\n" + row + "\n")
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:4: .*{why}"):
        ei.evaluate_instructions(str(path), policy="expert", out=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # refused before anything was written or run


# ------------------------------------------------------------------ the tiny set with the expert
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("evi") / "tiny"
    summary = ei.evaluate_instructions(TINY, policy="expert", out=out, progress=False)
    records = [json.loads(x) for x in (out / "records.jsonl").read_text().splitlines()]
    return out, summary, records


def _by(records, line, arm):
    [r] = [r for r in records if r["line"] == line and r["arm"] == arm]
    return r


def test_records_have_both_arms_parse_verdicts_and_seeds(tiny):
    out, summary, records = tiny
    assert len(records) == 6 and {(r["line"], r["arm"]) for r in records} == {(n, a) for n in (PLAIN, MISPARSED, SPATIAL) for a in ei.ARMS}
    for r in records:  # seeds from the base, the line and the episode index: the same on every run and worker
        assert r["seed"] == ei.INSTRUCTIONS_SEED + ei.LINE_STRIDE * r["line"] and r["k"] == 0 and r["scene"]
    plain = _by(records, PLAIN, "free-form")
    assert plain["parse"] == "right" and plain["ran"] and plain["told"] == "pick red soda can" and plain["episode_seed"] == plain["seed"]
    wrong, control = _by(records, MISPARSED, "free-form"), _by(records, MISPARSED, "unambiguous")
    assert wrong["parse"] == "wrong" and not wrong["ran"] and not wrong["success"] and wrong["reason"] == "misparsed: pick red apple"
    assert control["ran"] and control["told"] == "pick green apple" and control["targets"] == ["green_apple"]  # the EXPECTED scene
    free, ctl = _by(records, SPATIAL, "free-form"), _by(records, SPATIAL, "unambiguous")
    assert free["kind"] == "spatial" and free["reference"] == "left" and free["told"] == "pick soda can (the one on the left)"
    target = load_catalog().get(ctl["targets"][0])
    assert ctl["told"] == f"pick {target.name}" and target.id in {o.id for o in matching(load_catalog(), "soda can")}
    # the scene is built so that the reference means the target: it is the leftmost (smallest x) of the soda cans
    cans = [i for i, o in enumerate(ctl["objects"]) if o in {o.id for o in matching(load_catalog(), "soda can")}]
    assert len(cans) >= 2 and min(cans, key=lambda i: ctl["first_positions"][i][0]) == 0
    assert summary["parse"] == {"lines": 4, "right": 3} and summary["refuse"] == {"lines": 1, "refused": 1}
    assert [e["line"] for e in summary["parse_errors"]] == [MISPARSED]
    assert summary["all"]["free_form"]["episodes"] == summary["all"]["unambiguous"]["episodes"] == 3
    assert summary["all"]["free_form"]["success"] <= 2  # the misparsed line is a failure of the free-form arm
    report = (out / "report.md").read_text()
    assert "| pick | 3 | 2/3 |" in report and "| spatial: left | 1 | 1/1 |" in report and "Target (issue 15)" in report
    assert f"instructions_tiny.tsv:{MISPARSED} 'pick up the red apple': read as 'pick red apple'" in report


def test_jobs_carry_their_seeds_and_travel_to_worker_processes():
    import pickle

    lines = ei.read_free_text(ei.read_lines("tiny.tsv", Path(TINY)), progress=False)
    jobs = ei.plan(lines, 2, 100, ["other.tsv", "tiny.tsv"], done={lines[0].key() + (0, "free-form")})
    assert [(j.line.number, j.k, j.seed, j.arms) for j in jobs[:2]] == [(PLAIN, 0, 100 + ei.FILE_STRIDE + 1000 * PLAIN, ("unambiguous",)),
                                                                        (MISPARSED, 0, 100 + ei.FILE_STRIDE + 1000 * MISPARSED, ei.ARMS)]
    assert len(jobs) == 6 and jobs[3].seed == 100 + ei.FILE_STRIDE + 1000 * PLAIN + 1  # episode 1 of every line after episode 0
    assert pickle.loads(pickle.dumps(jobs)) == jobs  # spawned workers get them pickled


def test_both_arms_run_the_same_scene(tiny):
    _, _, records = tiny
    for line in (PLAIN, SPATIAL):
        a, b = _by(records, line, "free-form"), _by(records, line, "unambiguous")
        assert a["ran"] and b["ran"]
        assert a["objects"] == b["objects"] and a["first_positions"] == b["first_positions"] and a["episode_seed"] == b["episode_seed"]
    # and the spatial scene is not the plain one's: another seed, its own objects
    assert _by(records, SPATIAL, "unambiguous")["objects"] != _by(records, PLAIN, "unambiguous")["objects"]


def test_resume_after_a_partial_records_file_neither_redoes_nor_duplicates(tiny, tmp_path, monkeypatch):
    src, _, records = tiny
    out = tmp_path / "again"
    shutil.copytree(src, out)
    lines = (out / "records.jsonl").read_text().splitlines()
    kept = [x for x in lines if (json.loads(x)["line"], json.loads(x)["arm"]) in {(PLAIN, "free-form"), (PLAIN, "unambiguous"),
                                                                                 (MISPARSED, "free-form")}]
    (out / "records.jsonl").write_text("\n".join(kept) + "\n" + lines[-1][:40])  # and the half-written line of a killed run
    ran = []
    real = ei._run_job
    monkeypatch.setattr(ei, "_run_job", lambda job: ran.append((job.line.number, job.arms)) or real(job))
    ei.evaluate_instructions(TINY, policy="expert", out=out, progress=False)
    assert ran == [(MISPARSED, ("unambiguous",)), (SPATIAL, ei.ARMS)]
    again = (out / "records.jsonl").read_text().splitlines()
    assert again[:3] == kept and len(again) == 6
    keys = [(json.loads(x)["line"], json.loads(x)["arm"]) for x in again]
    assert len(set(keys)) == 6
    for x in again[3:]:  # what was run again is what the first run had
        r = json.loads(x)
        first = _by(records, r["line"], r["arm"])
        assert {k: v for k, v in r.items() if k != "seconds"} == {k: v for k, v in first.items() if k != "seconds"}
    ran.clear()
    ei.evaluate_instructions(TINY, policy="expert", out=out, progress=False)  # nothing left to do
    assert ran == [] and len((out / "records.jsonl").read_text().splitlines()) == 6
    with pytest.raises(ValueError, match="other settings"):
        ei.evaluate_instructions(TINY, policy="expert", detector="oracle", out=out, progress=False)


# ------------------------------------------------------------------ the command line
def test_the_eval_flag_dispatches(tmp_path, moo, capsys):
    from openmoo.cli import main

    out = tmp_path / "cli"
    assert main(["eval", "--instructions", TINY, "--policy", "expert", "--limit", "1", "--workers", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| pick | 1 | 1/1 |" in printed and f"results: {out}" in printed
    assert {json.loads(x)["line"] for x in (out / "records.jsonl").read_text().splitlines()} == {PLAIN}  # --limit 1: the first line
    code, err = moo(["eval", "--instructions", TINY, "--skills", "pick", "--out", str(tmp_path / "x")])
    assert code == 2 and "--skills does not apply" in err
    code, err = moo(["eval", "--instructions", str(tmp_path / "missing.tsv"), "--out", str(tmp_path / "x")])
    assert code == 2 and "missing.tsv': no such file, and not a set name (free-form)" in err
    code, err = moo(["eval", "--limit", "3", "--policy", "expert"])
    assert code == 2 and "--limit goes with --instructions" in err
    code, err = moo(["eval"])
    assert code == 2 and "--policy is required (or --instructions SET)" in err
    assert not (tmp_path / "x").exists()


def test_free_form_set_is_the_held_out_files():
    files = ei.instruction_files("free-form")
    assert files[0][0] == "tests/data/freeform_heldout6.tsv" and files[0][1].exists()
    assert [name for name, _ in files] == [f for f in ei.FREE_FORM if (files[0][1].parents[2] / f).exists()]


# ------------------------------------------------------------------ a policy that reads the mask
def test_free_form_arm_hands_moo_the_spatial_query_and_the_control_the_name(tmp_path):
    tsv = tmp_path / "one.tsv"
    tsv.write_text("pick the soda can on the left\tpick soda can (the one on the left)\n")
    ei.evaluate_instructions(str(tsv), policy="moo", detector="miniowl", out=tmp_path / "out", progress=False)
    free, ctl = (json.loads(x) for x in (tmp_path / "out" / "records.jsonl").read_text().splitlines())
    assert (free["arm"], ctl["arm"]) == ei.ARMS and free["ran"] and ctl["ran"]
    assert free["queries"] == ["soda can (the one on the left)"]  # every soda can's box, the resolver chooses
    assert ctl["queries"] == [load_catalog().get(ctl["targets"][0]).name]  # the target's own name, no reference
    assert free["first_positions"] == ctl["first_positions"]
    with pytest.raises(ValueError, match=rf"{re.escape(str(tsv))}:1: a spatial reference needs every box of a description from a learned detector"):
        ei.evaluate_instructions(str(tsv), policy="moo", detector="oracle", progress=False)
