"""The shapes of the experiments as data: a figure (``FigureSpec``), the variants it compares (``Variant``),
and the check that a spec's claims name its own variants and use the strong rule where their words ask
for it. The figures themselves, the budgets' use of them and the sweeps are in figures.py."""

from __future__ import annotations

from dataclasses import dataclass, field

from .claims import Claim, Question


@dataclass(frozen=True)
class Variant:
    """One learning curve of a figure: a directory name, a label, TrainConfig overrides.

    ``robustness_of``: this variant repeats that one under another protocol (e.g. scripted
    prey); its results are a robustness line in the report, not a test of the claims.
    ``source``: ``"<figure>/<variant>"`` where this variant is the runs of another figure's
    variant, read there and not run on its own (the conclusion's claims, tested on the figures' runs).
    """

    name: str
    label: str
    overrides: dict = field(default_factory=dict)
    robustness_of: str | None = None
    source: str | None = None


@dataclass(frozen=True)
class FigureSpec:
    """A figure: world, variants, what it tests (paper claims or project questions), and how it is run.

    ``x_axis``: what its curves are plotted against, ``games`` (episodes x worlds) or
    ``cpu_minutes``. ``seeds``: seeds this figure is meant for when not the budget's.
    ``seed_offset``: run k of a variant trains with seed ``seed_offset + k`` (a sweep uses
    seeds the figures do not, so that no figure is judged on the seeds it was tuned on).
    ``notes``: what a reader must know to read the results (written into the report).
    ``budget_figure``: the figure whose episode count a budget gives this spec (a sweep plays
    as many episodes as the figure it tunes); default its own name.
    """

    name: str
    title: str
    paper_figures: str
    preset: str
    variants: tuple[Variant, ...]
    claims: tuple[Claim, ...] = ()
    paper_episodes: int = 2000
    episodes_note: str = ""
    stages: int = 0  # > 0: split the run into this many equal stages (fig6)
    overrides: dict = field(default_factory=dict)  # TrainConfig overrides common to every variant
    origin: str = "paper"  # 'paper': claims of the paper; 'project': this project's questions; 'sweep'
    questions: tuple[Question, ...] = ()
    notes: tuple[str, ...] = ()
    x_axis: str = "games"
    seeds: int | None = None
    seed_offset: int = 0
    budget_figure: str | None = None

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise KeyError(f"{self.name} has no variant {name!r}; it has {', '.join(v.name for v in self.variants)}")

    @property
    def main_variants(self) -> tuple[Variant, ...]:
        return tuple(v for v in self.variants if v.robustness_of is None)

    @property
    def robustness(self) -> dict[str, str]:
        """main variant -> its robustness twin."""
        return {v.robustness_of: v.name for v in self.variants if v.robustness_of is not None}



def check_spec(spec: FigureSpec) -> FigureSpec:
    """Validate a spec's cross-references and its claims' strength words; returns it."""
    names = [v.name for v in spec.variants]
    if len(set(names)) != len(names):
        raise ValueError(f"{spec.name}: variant names repeat")
    if spec.origin not in ("paper", "project", "sweep") or spec.x_axis not in ("games", "cpu_minutes"):
        raise ValueError(f"{spec.name}: origin {spec.origin!r} or x_axis {spec.x_axis!r} unknown")
    for v in spec.variants:
        if v.robustness_of is not None:
            spec.variant(v.robustness_of)
    for claim in spec.claims:
        if not claim.tests and not claim.untestable:
            raise ValueError(f"{spec.name}: the claim {claim.quote[:60]!r}... has no test and no reason it has none")
        if claim.untestable:
            if claim.tests:
                raise ValueError(f"{spec.name}: the claim {claim.quote[:60]!r}... is untestable yet has tests")
            continue
        for t in claim.tests:
            for v, _ in t.reads():
                spec.variant(v)  # raises on a typo
        ordered = [t for t in claim.tests if t.kind in ("greater", "less")]
        if claim.strong and (not ordered or not all(t.strong for t in ordered)):
            raise ValueError(f"{spec.name}: the claim {claim.quote[:60]!r}... says a difference is large: its "
                             f"greater/less tests must be strong=True (the strong margin rule)")
        if not claim.strong and any(t.strong for t in claim.tests):
            raise ValueError(f"{spec.name}: the claim {claim.quote[:60]!r}... has a strong test but no strong word")
    return spec


