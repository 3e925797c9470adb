"""The vocabulary of the experiments' verdicts: statistics, tests, claims and questions.

A *claim* of the paper is tested by one or more ``Test``s: a statistic of each run's
logged metrics (``STATISTICS``; computed in data.py), compared across variants (or
stages of one variant) per seed, and judged from its 95% confidence interval
(``verdicts.verdict``). A claim that says a difference is large ("far", "much",
"clearly", "excellent") holds only when the CI clears ``STRONG_MARGIN_REL``. A
*question* (``Question``) is one of this project's own: it ranks a figure's variants
or asks which of them learned.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

# Statistic name -> description. The functions are in data.py (they read metrics);
# the names live here so that specs can be validated without importing the report.
WINDOWS = {"initial": "the evaluation before training", "early": "the first third of the evaluations",
           "final": "the last two evaluations",
           "overall": "the whole run (area under the evaluation curve over the games trained, divided by their number)"}
QUANTITIES = {
    "": "team return per game (the sum of the predators' returns)",
    "captures_": "captures per game (prey hit by at least capture_threshold predators at once)",
    "hits_": "hits per game (prey-steps in which at least one predator's attack hit the prey: the sum over k "
             "of hits_k)",
}
STAGES = {"early": "early stage (first third of the evaluations)", "middle": "middle stage (second third)",
          "later": "later stage (last third)", "overall": "whole run (every evaluation)"}
STATISTICS: dict[str, str] = {
    **{f"{q}{w}": f"mean {what} over {span}" for q, what in QUANTITIES.items() for w, span in WINDOWS.items()},
    **{f"p_{s}": f"cooperative capability P over the {span}: population std over the predators of each "
                 f"predator's mean return per game" for s, span in STAGES.items()},
    **{f"cv_{s}": f"coefficient of variation of the predators' contribution shares over the {span}: P divided "
                  f"by the predators' mean return per game (scale-free)" for s, span in STAGES.items()},
}



def statistics_legend() -> list[str]:
    """The statistics' names explained in a few lines (markdown list items), for the report."""
    return [
        "- `<quantity><window>`: the mean of a per-game quantity over a window of the run's evaluations; "
        "quantities: " + "; ".join(f"`{q or '(none)'}` {what}" for q, what in QUANTITIES.items()) + "; windows: "
        + "; ".join(f"`{w}` {span}" for w, span in WINDOWS.items()) + ".",
        "- `p_<stage>`: the cooperative capability P (paper eq. 12 with the square): the population std over the "
        "predators of each predator's mean return per game; stages `early`, `middle`, `later` (thirds of the "
        "run's evaluations) and `overall`.",
        "- `cv_<stage>`: the coefficient of variation of the predators' contribution shares over the stage: P "
        "divided by the predators' mean return per game, so scale-free (P grows with the rewards themselves).",
    ]


MARGIN_REL = 0.10
"""A plain comparison's margin: 10% of the larger |mean| of the two statistics."""
STRONG_MARGIN_REL = 0.25
"""A "far / much / clearly / excellent" comparison must clear 25% of the larger |mean|:
A at least 4/3 of B where both are positive."""
STRONG_WORDS = ("far", "much", "clear", "clearly", "excellent", "greatly", "huge")
_STRONG_RE = re.compile(r"\b(" + "|".join(STRONG_WORDS) + r")\b", re.IGNORECASE)
TEST_KINDS = ("greater", "less", "similar", "near_zero")


@dataclass(frozen=True)
class Test:
    """One comparison that decides (part of) a claim.

    ``kind``:

    - ``greater`` / ``less``: stat_a(a) - stat_b(b), per seed, is > 0 / < 0; with
      ``strong`` (the claim says "far", "much", ...) it must exceed the strong margin.
    - ``similar``: the difference lies within +-margin, margin = ``margin_rel`` times
      the larger |mean| of the two statistics.
    - ``near_zero``: stat_a(a) lies within +-margin of zero, margin = ``margin_rel``
      times |mean stat_b(b)| (the reference scale), or ``margin_abs`` when given.

    ``b`` and ``stat_b`` default to ``a`` and ``stat_a``; a test of one variant
    across two statistics (``learns``: final vs initial) names only ``a``.
    ``margin_rel`` defaults to ``MARGIN_REL``, or ``STRONG_MARGIN_REL`` with ``strong``.
    """

    kind: str
    a: str
    stat_a: str
    b: str | None = None
    stat_b: str | None = None
    margin_rel: float | None = None
    margin_abs: float | None = None
    strong: bool = False

    def __post_init__(self) -> None:
        if self.kind not in TEST_KINDS:
            raise ValueError(f"Test.kind {self.kind!r}: choose greater, less, similar or near_zero")
        for s in (self.stat_a, self.stat_b):
            if s is not None and s not in STATISTICS:
                raise ValueError(f"unknown statistic {s!r}; known: {', '.join(STATISTICS)}")
        if self.strong and self.kind not in ("greater", "less"):
            raise ValueError(f"Test.strong applies to greater/less tests, not {self.kind!r}")

    @property
    def var_b(self) -> str:
        return self.b if self.b is not None else self.a

    @property
    def st_b(self) -> str:
        return self.stat_b if self.stat_b is not None else self.stat_a

    @property
    def margin_fraction(self) -> float:
        if self.margin_rel is not None:
            return self.margin_rel
        return STRONG_MARGIN_REL if self.strong else MARGIN_REL

    def with_variants(self, rename: dict[str, str]) -> "Test":
        """The same test on other variants (``rename`` maps old -> new names; others kept)."""
        return Test(self.kind, rename.get(self.a, self.a), self.stat_a,
                    None if self.b is None else rename.get(self.b, self.b), self.stat_b,
                    self.margin_rel, self.margin_abs, self.strong)


@dataclass(frozen=True)
class Claim:
    """A statement of the paper (``quote``, verbatim), tested by ``tests`` (each judged on its own).

    ``reading`` says how the quote is read where that is not obvious from the tests.
    """

    quote: str
    tests: tuple[Test, ...]
    reading: str = ""

    @property
    def strong(self) -> bool:
        """Whether the quote claims a large difference ("far", "much", "clearly", ...)."""
        return bool(_STRONG_RE.search(self.quote))


QUESTION_KINDS = ("learns", "highest")


@dataclass(frozen=True)
class Question:
    """One of this project's questions about a figure's variants (not a claim of the paper).

    - ``learns``: which variants learned (final team return above initial, per variant).
    - ``highest``: which variant has the largest ``stat``, and which others it is
      separated from (the CI of the paired difference above 0).
    """

    text: str
    kind: str
    stat: str = "final"

    def __post_init__(self) -> None:
        if self.kind not in QUESTION_KINDS:
            raise ValueError(f"Question.kind {self.kind!r}: choose one of {', '.join(QUESTION_KINDS)}")
        if self.stat not in STATISTICS:
            raise ValueError(f"unknown statistic {self.stat!r}; known: {', '.join(STATISTICS)}")


# The questions a comparison of methods asks (a `ctde` figure is these plus its variants).
METHOD_QUESTIONS: tuple[Question, ...] = (
    Question("Which methods learn?", "learns"),
    Question("Which ends highest?", "highest", "final"),
    Question("Which learns fastest early?", "highest", "early"),
)
