"""Compose docs/reproduction.md from the experiments' output folders and the hand-written parts.

    python docs/reproduction/compose.py [RESULTS]      # RESULTS defaults to ./results

For each experiment it copies RESULTS/<name>/{summary.md, claims.md, *.png, episodes.jsonl} into
docs/reproduction/<name>/ and inlines the two reports (headings demoted under the experiment's
section), between head.md and discussion.md (written by hand, next to this file). The reports
themselves are what ``schemabot experiment`` wrote, unedited.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

from runtime.files import atomic_write

HERE = Path(__file__).resolve().parent
DOC = HERE.parent / "reproduction.md"
EXPERIMENTS = (
    "figure5-left",
    "training-size",
    "obstacle-target",
    "figure5-right",
    "wall-reward",
    "leak-tau",
    "no-walls",
    "lesions",
    "region-size",
    # learning while acting (ours, not the paper's): the schemas learn as they act ([learning])
    "online",
    "adaptation",
    "wedge",
    # against learned baselines (ours): PPO, SAC and CMA-ES trained in schemabot/Forage-v0 (the [rl] extra)
    "rl-baselines",
)
# how each experiment is run, where it is not the bundled one of that name
SPECS = {"wedge": "docs/reproduction/wedge/wedge.toml"}
# ours, run for the first time in the calibrated world: without results, "not run to its end yet"
# (the paper's experiments without results are "not rerun yet" there)
FIRST_RUN_HERE = ("online", "adaptation", "wedge", "rl-baselines")
TRAINED = ("rl-baselines",)  # experiments whose trained policies (with their training curves) are kept
IN_PROGRESS = HERE / "in-progress"  # episodes of an experiment not run to its end yet
DEVELOPMENT = HERE / "development" / "episodes.jsonl"
CALIBRATION = HERE / "calibration"
# The calibration's stages (docs/reproduction/calibration/README.md): file, seeds, what they were.
CALIBRATION_STAGES = (
    ("stage2-episodes.jsonl", (101, 130), "choice (development)"),
    ("stage3-episodes.jsonl", (131, 199), "confirmation (development, not looked at by the choice)"),
    ("evaluation-episodes.jsonl", (1, 20), "evaluation (the bundled experiments' seeds)"),
    ("unseen-episodes.jsonl", (1001, 1020), "unseen"),
)


def _lines(path: Path) -> list[dict]:
    """The JSON lines of an experiment's episodes file: header, episodes and sessions."""
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def section(name: str, results: Path) -> str:
    source, dest = results / name, HERE / name
    if not (source / "summary.md").exists() and name in FIRST_RUN_HERE:
        return in_progress(name)
    if not (source / "summary.md").exists():
        return (
            f"## {name}\n\nNot rerun yet in the calibrated world: `schemabot experiment {name}` runs it (see "
            f"above). Its run in the world of before: [before-calibration](reproduction/before-calibration/"
            f"README.md#{name}).\n"
        )
    dest.mkdir(exist_ok=True)
    for file in [*sorted(source.glob("*.png")), source / "episodes.jsonl", source / "summary.md", source / "claims.md"]:
        shutil.copy(file, dest / file.name)
    if name in TRAINED and (source / "trained").is_dir():
        shutil.copytree(source / "trained", dest / "trained", dirs_exist_ok=True)
        training_curves(dest / "trained", dest / "training-curves.png")

    def demote(text: str) -> str:
        text = re.sub(r"^(#+) ", lambda m: "##" + m.group(1) + " ", text, flags=re.M)
        return re.sub(r"\]\(([^)/]+\.png)\)", rf"](reproduction/{name}/\1)", text)

    lines = _lines(source / "episodes.jsonl")
    wall = wall_minutes(name, results) * 60.0
    episodes = [line for line in lines if line["type"] == "episode"]
    reused = sorted({Path(e["reused_from"]).name for e in episodes if "reused_from" in e})
    copied = sum(1 for e in episodes if "reused_from" in e)
    engines = sorted({line["engine_description"] for line in lines if line["type"] == "session"})
    pngs = sorted({p.name for p in [*source.glob("*.png"), *dest.glob("training-curves.png")]})
    figures = "".join(f"\n![{Path(p).stem}](reproduction/{name}/{p})\n" for p in pngs)
    recipes = [json.loads(r.read_text(encoding="utf-8"))["figures"] for r in sorted(dest.glob("trained/*.recipe.json"))]
    cpu, walls = (sum(r[key] for r in recipes) / 3600 for key in ("cpu_seconds", "wall_seconds"))
    trainings = (
        f" Before them, {len(recipes)} trainings: {cpu:.1f} h of CPU (the sum of their wall times "
        f"{walls:.1f} h; they ran two or three at a time), from their recipes in `trained/`."
        if recipes
        else ""
    )
    head = (
        f"## {name}\n\n{len(episodes) - copied} episodes run in {wall / 60:.1f} min of wall time "
        + f"({'; '.join(engines) or 'local engine, 2 workers'})"
        + (f"; {copied} copied from {', '.join(f'`{r}`' for r in reused)} with `--reuse`" if copied else "")
        + f". Raw data: [reproduction/{name}/episodes.jsonl](reproduction/{name}/episodes.jsonl) "
        "(`schemabot report` rebuilds the report from it). Obstacle schemas of its schema conditions "
        f"(`[schemas] obstacle_target`): {obstacle_targets(name, results)}.{trainings}\n"
    )
    return (
        head
        + figures
        + "\n"
        + demote((source / "summary.md").read_text(encoding="utf-8"))
        + "\n"
        + demote((source / "claims.md").read_text(encoding="utf-8"))
    )


def training_curves(trained: Path, out: Path) -> None:
    """training-curves.png: each algorithm and budget's training episodes' return against samples.

    The return of a training episode (of the policy as it explores: PPO's and SAC's sampled
    actions, CMA-ES's candidates; not the exported mean action) is drawn per 10 simulated minutes
    (CMA-ES's fitness episodes are shorter than PPO's and SAC's), averaged in 15 log-spaced bins
    of samples per training, then over training seeds (mean, and the band from the lowest to the
    highest seed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    runs: dict[str, list[tuple[np.ndarray, np.ndarray, int]]] = {}
    for path in sorted(trained.glob("*.json")):
        if path.name.endswith(".recipe.json"):
            continue
        policy = json.loads(path.read_text(encoding="utf-8"))
        recipe = json.loads(path.with_name(path.stem + ".recipe.json").read_text(encoding="utf-8"))["recipe"]
        curve, steps = policy["training"], recipe["train"]["steps"]
        samples = np.array(curve["samples"], dtype=float)
        returns = np.array(curve["episode_return"], dtype=float) * 600.0 / curve["episode_seconds"]
        runs.setdefault(f"{recipe['train']['trainer']} {steps // 1000}k", []).append((samples, returns, steps))
    # The sweep figure's order of lines (scenarios/experiments/rl-baselines.toml), so that an
    # algorithm has the same colour in both figures; an algorithm it does not name comes after.
    order = ("ppo", "sac", "cma-es")

    def place(item: tuple[str, list]) -> tuple[int, str, int]:
        trainer = item[0].split()[0]
        return (order.index(trainer) if trainer in order else len(order), trainer, item[1][0][2])

    runs = dict(sorted(runs.items(), key=place))  # each algorithm's budgets in increasing order
    fig, ax = plt.subplots(figsize=(8, 4.5))
    colors: dict[str, str] = {}
    smallest: dict[str, int] = {}  # each algorithm's smallest (first) budget: drawn solid, the larger ones dashed
    for label, trainings in runs.items():
        steps = trainings[0][2]
        edges = np.concatenate([[0.0], np.geomspace(250.0, steps, 15)])  # log-spaced, as the axis
        middles = np.concatenate([[125.0], np.sqrt(edges[1:-1] * edges[2:])])
        per_seed = []
        for samples, returns, _ in trainings:
            index = np.digitize(samples, edges[1:-1])
            per_seed.append([returns[index == i].mean() if np.any(index == i) else np.nan for i in range(15)])
        values = np.array(per_seed)
        kept = ~np.all(np.isnan(values), axis=0)  # a bin no training episode ended in is left out
        values, x = values[:, kept], middles[kept]
        mean = np.nanmean(values, axis=0)
        trainer = label.split()[0]
        color = colors.setdefault(trainer, f"C{len(colors)}")  # one colour per algorithm
        style = "-" if steps == smallest.setdefault(trainer, steps) else "--"
        ax.plot(x, mean, style, color=color, marker="o", markersize=3, label=f"{label} ({len(trainings)} seeds)")
        ax.fill_between(x, np.nanmin(values, axis=0), np.nanmax(values, axis=0), color=color, alpha=0.12)
    ax.set_xscale("log")
    ax.set_xlabel("training samples (environment steps)")
    ax.set_ylabel("training episode return per 600 s [reward·s]")
    ax.set_title("Training curves (mean over training seeds; band: lowest to highest seed)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def in_progress(name: str) -> str:
    """The section of an experiment not run to its end: how far it got, and how to continue it."""
    spec = SPECS.get(name, name)
    path = IN_PROGRESS / name / "episodes.jsonl"
    if not path.exists():
        return f"## {name}\n\nNot run yet: `schemabot experiment {spec} --out results/{name}` runs it.\n"
    lines = _lines(path)
    header = next(line for line in lines if line["type"] == "header")
    planned = header["spec"]["experiment"]["seeds"] * len(header["spec"]["condition"])
    done = sum(1 for line in lines if line["type"] == "episode")
    return (
        f"## {name}\n\nNot run to its end yet: {done} of its {planned} episodes are done, in "
        f"[reproduction/in-progress/{name}/](reproduction/in-progress/{name}/episodes.jsonl); no figure or "
        f"claim of it is reported until it is whole. To continue it: `mkdir -p results && cp -r "
        f"docs/reproduction/in-progress/{name} results/ && schemabot experiment {spec} --out results/{name} "
        "--resume`.\n"
    )


def obstacle_targets(name: str, results: Path) -> str:
    """What the obstacle schemas of RESULTS/<name>'s schema conditions predicted, from its fingerprint.

    A condition's ``[schemas]`` is left out of the fingerprint while it holds the values every run
    had before the section existed (``SchemasSection.FINGERPRINT_OMITTED_WHEN``: ``"end"``).
    """
    path = results / name / "episodes.jsonl"
    if not path.exists():
        return ""
    header = next(line for line in _lines(path) if line["type"] == "header")
    targets = set()
    for condition in header["fingerprint"]["conditions"].values():
        if condition.get("controller", {}).get("kind") in (None, "random"):
            continue
        targets.add(condition.get("schemas", {}).get("obstacle_target", "end"))
    return " and ".join(f"`{t}`" for t in sorted(targets))


def claims_table(results: Path) -> str:
    """Every claim of every experiment that ran, with its verdict (from each claims.md)."""
    lines = ["| claim | source | experiment | obstacle schemas | verdict |", "|---|---|---|---|---|"]
    for name in EXPERIMENTS:
        path = results / name / "claims.md"
        if not path.exists() and name in FIRST_RUN_HERE:
            lines.append(f"| *(not run to its end yet)* | | [{name}](#{name}) | | |")
            continue
        if not path.exists():
            lines.append(f"| *(not run yet with the current defaults)* | | {name} | | |")
            continue
        targets = obstacle_targets(name, results)
        for row in path.read_text(encoding="utf-8").splitlines():
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", row.strip().strip("|"))]  # not on an escaped \|
            if len(cells) >= 6 and cells[0].isdigit():
                lines.append(f"| {cells[1]} | {cells[2]} | [{name}](#{name}) | {targets} | {cells[4]} |")
    return "\n".join(lines) + "\n"


def development_section() -> str:
    """The development grid (seeds 101-108, 180 s), one row per configuration, paired with random."""
    import statistics

    rows = [json.loads(line) for line in DEVELOPMENT.read_text(encoding="utf-8").splitlines()]
    keys = ("process", "valuation", "contact_reach", "obstacle_weight", "replace_rule", "replace_margin", "min_dwell")
    groups: dict[tuple, dict[int, dict]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in keys), {})[row["seed"]] = row
    random = {k[2]: v for k, v in groups.items() if k[0] == "random"}
    lines = [
        "| process | valuation | reach [m] | wall weight | replacement | margin | dwell [s] | n | "
        "− random (contact yardstick, paired; ± se) | wall contact [s] | actions per 600 s |",
        "|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key, episodes in sorted(groups.items(), key=lambda kv: (kv[0][0] != "random", kv[0])):
        process, valuation, reach, weight, rule, margin, dwell = key
        if (weight != 1.0 and process != "random") or (process == "random" and reach != 0.2):
            continue  # scored under another weight, or random under another yardstick: not shown
        floor = random.get(reach, {})
        seeds = sorted(s for s in episodes if s in floor and 101 <= s <= 108)
        if process == "random" or len(seeds) < 2:
            diff_text = "—"
        else:
            diffs = [episodes[s]["accumulated_reward_contact"] - floor[s]["accumulated_reward_contact"] for s in seeds]
            diff_text = f"{statistics.mean(diffs):+.1f} ± {statistics.stdev(diffs) / len(diffs) ** 0.5:.1f}"
        chosen = [episodes[s] for s in sorted(episodes) if 101 <= s <= 108]
        contact = statistics.mean(e["wall_contact_seconds"] for e in chosen)
        actions = statistics.mean(e["actions"] for e in chosen) * 600.0 / 180.0
        moving = process in ("continuous", "continuous-leaky")
        lines.append(
            f"| {process} | {valuation} | {reach:g} | {weight:g} | {rule if moving else '—'} | "
            f"{margin:g} | {dwell:g} | {len(chosen)} | {diff_text} | {contact:.1f} | {actions:.0f} |"
        )
    return "\n".join(lines) + "\n"


def calibration_section() -> str:
    """The calibrated world's reference policies at every stage of the round, with criteria a-c."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("calibration_round", CALIBRATION / "round.py")
    round_module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = round_module  # its dataclasses look their module up while defined
    spec.loader.exec_module(round_module)  # type: ignore[union-attr]
    chosen = json.loads((CALIBRATION / "stage3.json").read_text(encoding="utf-8"))[0]
    reward = round_module.Reward(*(v for v in round_module.DEFAULT_CHOICE))
    lines = [
        "| seeds | stage | n per policy | random | still | flee | forager | a | b | c (Holm p, largest) "
        "| smallest slack |",
        "|---|---|---:|---:|---:|---:|---:|---|---|---|---:|",
    ]
    for name, (first, last), what in CALIBRATION_STAGES:
        path = CALIBRATION / name
        if not path.exists():
            lines.append(f"| {first}–{last} | {what} | not run yet | | | | | | | | |")
            continue
        rows = [r for r in round_module.load(str(path), first, last) if r["config"] == chosen["name"]]
        values = round_module.setting_values(rows, reward)
        result = round_module.criteria(values)
        m, sl = result["mean"], result["slacks"]
        a = "holds" if sl["a_low"] >= 0 and sl["a_high"] >= 0 else "fails"
        b = "holds" if sl["b_still"] >= 0 and sl["b_flee"] >= 0 else "fails"
        c_ok = all(sl[f"c_{o}"] >= 0 for o in ("random", "still", "flee")) and all(p < 0.05 for p in result["p_holm"])
        lines.append(
            f"| {first}–{last} | {what} | {len(values['random'])} | {m['random']:.1f} | {m['still']:.1f} | "
            f"{m['flee']:.1f} | {m['forager']:.1f} | {a} | {b} | {'holds' if c_ok else 'fails'} "
            f"({max(result['p_holm']):.1g}) | {result['smallest_slack']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def wall_minutes(name: str, results: Path) -> float:
    """Wall time of every session that ran episodes of RESULTS/<name> [min]."""
    path = results / name / "episodes.jsonl"
    if not path.exists():
        return 0.0
    return sum(line["wall_seconds"] for line in _lines(path) if line["type"] == "session") / 60.0


REFERENCES = HERE.parent.parent / "scenarios" / "references.json"


def write_references(results: Path) -> None:
    """scenarios/references.json: random actions' accumulated reward in figure5-left (mean, 95 % CI).

    ``schemabot run`` prints it beside an episode of the same duration scored by the same reward
    (``robot.wiring.reference_lines``), so a reader knows what a number means.
    """
    from scipy import stats

    path = results / "figure5-left" / "episodes.jsonl"
    if not path.exists():
        return
    lines = _lines(path)
    duration = next(line for line in lines if line["type"] == "header")["fingerprint"]["duration"]
    figures = [line["figures"] for line in lines if line["type"] == "episode" and line["condition"] == "random"]
    values = [f["accumulated_reward"] for f in figures]
    rewards = {f["reward"] for f in figures}
    if len(values) < 2 or len(rewards) != 1:
        return
    mean = sum(values) / len(values)
    sem = stats.sem(values)
    half = stats.t.ppf(0.975, len(values) - 1) * sem
    reference = {
        "label": "random actions",
        "source": "docs/reproduction.md, figure5-left",
        "seeds": f"1-{len(values)}",
        "duration": duration,
        "reward": rewards.pop(),
        "mean": round(mean, 3),
        "ci95": [round(mean - half, 3), round(mean + half, 3)],
    }
    atomic_write(REFERENCES, json.dumps({"references": [reference]}, indent=2, ensure_ascii=False) + "\n")
    print(f"wrote {REFERENCES}")


def main(argv: list[str]) -> int:
    results = Path(argv[0] if argv else "results")
    minutes = {name: wall_minutes(name, results) for name in EXPERIMENTS}
    total = sum(minutes.values())
    parts = [
        (HERE / "head.md").read_text(encoding="utf-8").rstrip()
        + "\n"
        + f"- **Wall time:** {int(total // 60)} h {total % 60:.0f} min in all on the 2 cores ("
        + ", ".join(f"{name} {m:.1f} min" for name, m in minutes.items() if m)
        + "; episodes copied with `--reuse` cost nothing; trainings are counted in their experiment's section).\n"
    ]
    parts[0] = parts[0].replace("<!-- development table -->", development_section())
    parts[0] = parts[0].replace("<!-- calibration table -->", calibration_section())
    parts[0] = parts[0].replace("<!-- claims table -->", claims_table(results))
    parts += [section(name, results) for name in EXPERIMENTS]
    parts.append((HERE / "discussion.md").read_text(encoding="utf-8"))
    atomic_write(DOC, "\n\n".join(part.strip() + "\n" for part in parts))
    print(f"wrote {DOC}")
    write_references(results)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
