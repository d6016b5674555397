"""Reports: statistics, markdown tables and charts for evaluations, learning curves and training runs.
Nothing here runs a policy or the simulator; it reads the records and files the others write.

    wilson(7, 20)                                   # Wilson 95 % interval of 7 successes in 20
    summarize(records)                              # success per skill x split, per object
    print(format_table(summary, skills, splits))    # markdown
    plot_training("runs/moo/metrics.csv", "runs/moo/learning.png")
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


# ------------------------------------------------------------------------------ training runs
def read_metrics(path: str | Path) -> list[dict]:
    """``metrics.csv`` rows as dicts of floats (empty cells left out)."""
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in r.items() if v not in ("", None)} for r in csv.DictReader(f)]


def plot_training(metrics_csv: str | Path, path: str | Path) -> Path:
    """Training loss and held-out teacher-forced translation error (all steps and per skill) against steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(metrics_csv)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    ax1.plot([r["step"] for r in rows], [r["loss"] for r in rows], lw=0.8)
    ax1.set_xlabel("step")
    ax1.set_ylabel("training loss")
    ax1.grid(alpha=0.3)
    val = [r for r in rows if "val_trans_cm" in r]
    keys = sorted(k for k in (val[-1] if val else {}) if k.startswith("val_") and k.endswith("/trans_cm"))
    for k in ["val_trans_cm", *keys]:
        pts = [(r["step"], r[k]) for r in val if k in r]
        if pts:
            label = "all skills" if k == "val_trans_cm" else k[4:].split("/")[0]
            ax2.plot(*zip(*pts), "o-" if k == "val_trans_cm" else ".-", lw=2 if k == "val_trans_cm" else 0.8, label=label, ms=3)
    ax2.set_xlabel("step")
    ax2.set_ylabel("held-out translation error per step (cm)")
    ax2.set_ylim(bottom=0)
    ax2.grid(alpha=0.3)
    if val:
        ax2.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------ statistics
def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def summarize(records: list[dict]) -> dict:
    """Success per skill x split (+ Wilson intervals), per skill and split averages, per object."""
    cells: dict[str, dict] = {}
    objects: dict[str, dict] = {}
    endings: dict[str, dict] = {}
    for r in records:
        c = cells.setdefault(f"{r['skill']}/{r['split']}", {"skill": r["skill"], "split": r["split"], "success": 0, "episodes": 0, "not_found": 0})
        c["success"] += r["success"]
        c["episodes"] += 1
        c["not_found"] += r["not_found"]
        o = objects.setdefault(r["target"], {"success": 0, "episodes": 0, "split": r["split"]})
        o["success"] += r["success"]
        o["episodes"] += 1
        if not r["success"]:  # records written before endings were recorded say "not recorded"
            e = endings.setdefault(r["skill"], {"failures": 0, "time_limit": 0, "kinds": {}})
            e["failures"] += 1
            e["time_limit"] += bool(r.get("time_limit", False))
            kind = r.get("ending", "not recorded")
            e["kinds"][kind] = e["kinds"].get(kind, 0) + 1
    for c in list(cells.values()) + list(objects.values()):
        c["rate"] = c["success"] / c["episodes"]
        c["ci95"] = list(wilson(c["success"], c["episodes"]))
    by_split: dict[str, list] = {}
    for c in cells.values():
        by_split.setdefault(c["split"], []).append(c["rate"])
    return {
        "cells": cells,
        "split_mean": {s: float(np.mean(v)) for s, v in by_split.items()},  # mean over skills, as in the paper's figure
        "per_object": dict(sorted(objects.items())),
        "endings": {sk: e | {"kinds": dict(sorted(e["kinds"].items(), key=lambda kv: (-kv[1], kv[0])))}
                    for sk, e in endings.items()},  # per skill, failures by how they ended, most frequent first
        "episodes": len(records),
    }


# ------------------------------------------------------------------------------ evaluation tables and charts
def _pct(c: dict) -> str:
    lo, hi = c["ci95"]
    return f"{100 * c['rate']:.0f} % ({c['success']}/{c['episodes']}, {100 * lo:.0f}-{100 * hi:.0f})"


def format_table(summary: dict, skills: list[str], splits: list[str]) -> str:
    """Markdown: skills as rows, splits as columns, success with Wilson 95 % interval."""
    p = summary["policy"]
    modality = summary["settings"].get("modality", "text")  # results written before modalities were text
    if p["policy"] == "expert":
        det = "no detector"
    elif modality == "click":
        det = "modality `click` (ground-truth box centres as the mask's dots, no detector)"
    else:
        det = f"detector `{summary['settings']['detector']}`, modality `{modality}`"
    lines = [
        f"**{p['policy']}** ({p['kind']}), {det}, variant `{summary['settings']['variant']}`, "
        f"seeds {summary['settings']['seeds'][0]}-{summary['settings']['seeds'][1]}, openmoo {summary['code_version']}",
        "",
        "| skill | " + " | ".join(splits) + " |",
        "|---|" + "---|" * len(splits),
    ]
    for sk in skills:
        row = [_pct(summary["cells"][f"{sk}/{sp}"]) if f"{sk}/{sp}" in summary["cells"] else "-" for sp in splits]
        lines.append(f"| {sk} | " + " | ".join(row) + " |")
    lines.append("| **mean over skills** | " + " | ".join(f"**{100 * summary['split_mean'].get(sp, 0):.0f} %**" for sp in splits) + " |")
    return "\n".join(lines)


def format_endings(summary: dict, skills: list[str]) -> str:
    """Markdown, under a heading: per skill, how its failed episodes ended (``openmoo.sim.skills.ENDINGS``),
    most frequent first, over all splits, and how many of them ran to the time limit; "" where none failed."""
    rows = [(sk, summary["endings"][sk]) for sk in skills if sk in summary["endings"]]
    if not rows:
        return ""
    lines = ["How the failures ended:", "", "| skill | failures | how they ended | at the time limit |", "|---|---|---|---|"]
    for sk, e in rows:
        kinds = ", ".join(f"{k} {n}" for k, n in e["kinds"].items())
        lines.append(f"| {sk} | {e['failures']} | {kinds} | {e['time_limit']} |")
    return "\n".join(lines)


def format_objects(summary: dict) -> str:
    lines = ["| object | split | success |", "|---|---|---|"]
    for name, o in summary["per_object"].items():
        lines.append(f"| {name} | {o['split']} | {_pct(o)} |")
    return "\n".join(lines)


def format_comparison(summaries: dict[str, dict], splits: list[str]) -> str:
    """One row per policy: mean success over skills per split."""
    lines = ["| policy | " + " | ".join(splits) + " |", "|---|" + "---|" * len(splits)]
    for name, s in summaries.items():
        lines.append(f"| {name} | " + " | ".join(f"{100 * s['split_mean'].get(sp, 0):.0f} %" for sp in splits) + " |")
    return "\n".join(lines)


def plot_comparison(summaries: dict[str, dict], skills: list[str], splits: list[str], path: str | Path) -> Path:
    """Bar chart: one panel per split, skills on the x axis, one bar per policy, Wilson intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = skills + (["mean"] if len(skills) > 1 else [])
    fig, axes = plt.subplots(1, len(splits), figsize=(4.2 * len(splits), 3.6), sharey=True, squeeze=False)
    width = 0.8 / max(1, len(summaries))
    for ax, sp in zip(axes[0], splits):
        for j, (name, s) in enumerate(summaries.items()):
            rates, err = [], [[], []]
            for sk in groups:
                if sk == "mean":
                    r, lo, hi = s["split_mean"].get(sp, 0), None, None
                else:
                    c = s["cells"].get(f"{sk}/{sp}")
                    r, (lo, hi) = (c["rate"], c["ci95"]) if c else (0.0, (0.0, 0.0))
                rates.append(100 * r)
                err[0].append(100 * (r - lo) if lo is not None else 0)
                err[1].append(100 * (hi - r) if hi is not None else 0)
            x = np.arange(len(groups)) + (j - (len(summaries) - 1) / 2) * width
            ax.bar(x, rates, width, yerr=err, capsize=2, label=name)
        ax.set_title(sp.replace("_", " "))
        ax.set_xticks(np.arange(len(groups)), [g.replace("_", "\n") for g in groups], fontsize=8)
        ax.set_ylim(0, 105)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("success %")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", ncol=len(names), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path



def plot_curve(curve: dict, path: str | Path, metrics_csv: str | Path | None = None) -> Path:
    """Closed-loop success (mean over the curve's skills, with the Wilson interval of the pooled
    episodes) against training minutes; beside it, when the run logged one, the held-out
    teacher-forced translation error from ``metrics.csv`` on the same time axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    val = [r for r in read_metrics(metrics_csv) if "val_trans_cm" in r and "train_minutes" in r] if metrics_csv and Path(metrics_csv).exists() else []
    fig, axes = plt.subplots(1, 2 if val else 1, figsize=(10 if val else 5, 3.4), squeeze=False)
    ax = axes[0][0]
    minutes = [p["train_minutes"] for p in curve["points"]]
    for sp in curve["splits"]:
        rates, lo, hi = [], [], []
        for p in curve["points"]:
            cells = [c for k, c in p["cells"].items() if k.endswith(f"/{sp}")]
            k, n = sum(c["success"] for c in cells), sum(c["episodes"] for c in cells)
            a, b = wilson(k, n)
            r = 100 * p["split_mean"].get(sp, 0)
            rates.append(r)
            lo.append(max(0.0, r - 100 * a))
            hi.append(max(0.0, 100 * b - r))
        ax.errorbar(minutes, rates, yerr=[lo, hi], fmt="o-", capsize=3, label=sp)
    ax.set_xlabel("training minutes (wall clock on the machine that trained it)")
    ax.set_ylabel(f"closed-loop success % ({', '.join(curve['skills'])})")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{Path(curve['run']).name}: {curve['episodes_per_cell']} episodes per cell, Wilson 95 %", fontsize=9)
    if val:
        ax2 = axes[0][1]
        ax2.plot([r["train_minutes"] for r in val], [r["val_trans_cm"] for r in val], "o-", ms=3)
        ax2.set_xlabel("training minutes")
        ax2.set_ylabel("held-out translation error per step (cm)")
        ax2.set_ylim(bottom=0)
        ax2.grid(alpha=0.3)
        ax2.set_title("teacher-forced, validation episodes", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
