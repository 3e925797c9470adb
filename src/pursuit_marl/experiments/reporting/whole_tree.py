"""The report's sections about the whole results tree rather than one figure: the shared prey and their
check, the deviations of the runs' settings from the paper's, which figures share runs, the budgets."""

from __future__ import annotations

from pathlib import Path

from ...errors import ConfigError
from ...training.config import TrainConfig
from ..judging.inference import range_ci95
from ...training.prey import read_check
from ..judging.deviations import deviations
from ..specs.shared_prey import PREY_FIGURE
from ..specs.figures import BUDGETS, FIGURE_NAMES, FigureSpec
from .markdown import cell as _cell
from .markdown import ci as _ci
from .markdown import seed_ranges
from .markdown import short as _short


def deviations_markdown(figures: list[tuple[FigureSpec, dict]]) -> list[str]:
    found, same = deviations(figures)
    lines = ["## Deviations from the paper", "",
             "Computed from the runs' config.json against the paper's values (Table 2, Algorithm 1, the figures' "
             "game counts, learned prey, convolutional layers); each difference with its size and the runs it "
             "applies to. The budget comes first, in totals per run: the paper's are its figure's games times "
             "Algorithm 1's 1000 updates of 512 transitions after each 400-step game.", "",
             "| setting | paper (source) | these runs | size | runs |", "|---|---|---|---|---|"]
    for d in found:
        for i, (value, size, where) in enumerate(d.groups):
            head = (f"{_cell(d.setting.name)} | {_cell(d.paper)} ({_cell(d.setting.source)})" if i == 0 else "″ | ″")
            lines.append(f"| {head} | {_cell(value)} | {_cell(size)} | {_cell(_where(where))} |")
    lines.append("")
    if same:
        lines += [f"As the paper in every run: {', '.join(same)}.", ""]
    return lines


def _where(names: list[str]) -> str:
    figures = sorted({n.split("/")[0] for n in names}, key=lambda f: FIGURE_NAMES.index(f) if f in FIGURE_NAMES else 99)
    if len(names) > 6:
        return f"{len(names)} variants of {', '.join(figures)}"
    return ", ".join(names)


PREY_CHECK_TEXT = (
    "Each world's prey, checked on fixed games of their own (1000, apart from the evaluations'; the same for every "
    "pairing): scripted greedy and random predators against scripted fleeing prey, scripted random prey and the "
    "trained prey (mean over the prey seeds of each seed's mean per game, 95% CI over the seeds; scripted prey: "
    "95% CI over the games). The prey are worth hunting where greedy predators score no more per game against them "
    "than against random prey. What the same reference teams score on each run's own evaluation games is in every "
    "figure's tables and plots.")


def prey_markdown(results: Path) -> list[str]:
    """The shared prey, validated: greedy and random predators against fleeing, random and trained prey."""
    root = results / PREY_FIGURE
    lines = ["## The shared prey", ""]
    presets = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    checks = {p.name: sorted((c for c in (read_check(d) for d in p.glob("seed*")) if c), key=lambda c: c["prey_seed"])
              for p in presets}
    if not any(checks.values()):
        return lines + [f"No checked prey under `{root.as_posix()}`.", ""]
    lines += [PREY_CHECK_TEXT, ""]
    for preset, seeds in checks.items():
        for w, first in enumerate(seeds[0]["worlds"] if seeds else []):
            world = first["world"]
            worth = sum(s["worlds"][w]["worth_hunting"] for s in seeds)
            lines += [f"`{preset}` ({world['num_obstacles']} obstacles, {world['reward_mode']} reward, "
                      f"{first['games']} games; prey seeds {seed_ranges([s['prey_seed'] for s in seeds])}): "
                      f"worth hunting for **{worth} of {len(seeds)}** prey seeds.", "",
                      "| predators | prey | team return / game | hits / game | captures / game |",
                      "|---|---|---|---|---|", *_check_rows(seeds, w, first), ""]
    return lines


def _check_rows(seeds: list[dict], w: int, first: dict) -> list[str]:
    rows = []
    for hunters in ("greedy", "random"):
        for prey in ("flee", "random", "trained"):
            key = f"{hunters}_vs_{prey}"
            if prey == "trained":
                cells = [_ci(range_ci95([s["worlds"][w]["table"][key][m] for s in seeds]))
                         for m in ("team_return_mean", "hits_per_game", "captures_per_game")]
            else:
                e = first["table"][key]
                cells = [_ci((e["team_return_mean"], *e["team_return_ci95"])), _ci((e["hits_per_game"], *e["hits_ci95"])),
                         _ci((e["captures_per_game"], *e["captures_ci95"]))]
            rows.append(f"| {hunters} | {prey} | " + " | ".join(cells) + " |")
    return rows


def shared_runs(loaded) -> list[list[str]]:
    """Groups of "<figure>/<variant>" that are the same runs (the same settings and seeds, trained once and
    copied), so that their tests share data; ``loaded``: (spec, runs) pairs."""
    from ..running.results_tree import settings_key

    by_key: dict[str, list[str]] = {}
    for spec, runs in loaded:
        for variant, seeds in runs.items():
            first = seeds[min(seeds)]
            try:
                key = settings_key(TrainConfig.from_dict(first.config))
            except (ConfigError, TypeError):
                continue
            by_key.setdefault(key, []).append(f"{spec.name}/{variant}")
    return [names for names in by_key.values() if len(names) > 1]


def shared_line(figure: str, groups: list[list[str]], labels: dict[str, str]) -> str:
    """For one figure: which of its variants are the same runs as other figures' (empty if none)."""
    parts = []
    for names in groups:
        mine = [n for n in names if n.split("/", 1)[0] == figure]
        others = [n for n in names if n not in mine]
        for n in mine:
            if others:
                parts.append(f"{labels.get(n.split('/', 1)[1], n)} = {', '.join(others)}")
    if not parts:
        return ""
    return ("**Runs shared with other figures** (the same settings and seeds, trained once): " + "; ".join(parts)
            + ". Their verdicts there read the same data: not independent evidence.")


def shared_summary(groups: list[list[str]]) -> list[str]:
    if not groups:
        return []
    return ["Runs shared between figures (the same settings and seeds, trained once and copied): "
            + "; ".join(" = ".join(names) for names in groups)
            + ". Tests that read these variants read the same data: they are not independent evidence.", ""]


def budgets_markdown() -> list[str]:
    lines = ["## Budgets", "", "Each budget's settings (TrainConfig fields written into every run's config.json); "
             "`seeds` is the seed count fixed in advance that every test of a figure run at that budget reads:", ""]
    for b in BUDGETS.values():
        lines += [f"- **{b.name}**: {b.description}. " + ", ".join(f"`{k}={_short(v)}`" for k, v in b.settings().items()),
                  ""]
    return lines
