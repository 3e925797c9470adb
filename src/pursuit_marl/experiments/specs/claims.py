"""The vocabulary of the experiments' verdicts: statistics, tests, claims and questions.

A *claim* of the paper is tested by one or more ``Test``s: a statistic of each run's
logged metrics (``STATISTICS``; computed in judging/run_statistics.py), compared across variants (or
stages of one variant) per seed, and judged from its 95% confidence interval
(``verdicts.verdict``). A claim that says a difference is large ("far", "much",
"clearly", "excellent") holds only when the CI clears ``STRONG_MARGIN_REL``. A
*question* (``Question``) is one of this project's own: it ranks a figure's variants
or asks which of them learned.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

# Statistic name -> description. The functions are in judging/run_statistics.py (they read metrics);
# the names live here so that specs can be validated without importing the report.
WINDOWS = {"initial": "the evaluation before training",
           "early": "the first third of the evaluations after training (the untrained one excluded)",
           "final": "the last two evaluations",
           "overall": "the whole run (area under the evaluation curve over the games trained, divided by their number)"}
QUANTITIES = {
    "": "team return per game (the sum of the predators' returns)",
    "captures_": "captures per game (prey hit by at least capture_threshold predators at once)",
    "hits_": "hits per game (prey-steps in which at least one predator's attack hit the prey: the sum over k "
             "of hits_k)",
}
STAGES = {"early": "early stage (first third of the evaluations after training)", "middle": "middle stage (second third)",
          "later": "later stage (last third)", "overall": "whole run (every evaluation after training)"}
# The windows a team return is also read in as a fraction of the reference greedy team's, so that worlds whose
# prey differ in difficulty compare (Fig. 9: greedy scores several times as much with obstacles as without).
RELATIVE_WINDOWS = ("early", "final", "overall")
VS_GREEDY = "_vs_greedy"
STATISTICS: dict[str, str] = {
    **{f"{q}{w}": f"mean {what} over {span}" for q, what in QUANTITIES.items() for w, span in WINDOWS.items()},
    **{f"p_{s}": f"cooperative capability P over the {span}: population std over the predators of each "
                 f"predator's mean return per game" for s, span in STAGES.items()},
    **{f"cv_{s}": f"coefficient of variation of the predators' contribution shares over the {span}: P divided "
                  f"by the predators' mean return per game (scale-free)" for s, span in STAGES.items()},
    **{f"{w}{VS_GREEDY}": f"mean team return per game over {WINDOWS[w]}, as a fraction of the scripted greedy "
                          f"predators' return against the same prey on the same games" for w in RELATIVE_WINDOWS},
}


def window_of(stat: str) -> str | None:
    """Which part of a run a statistic reads: 'initial', 'early', 'final' (the last evaluations, or the later
    stage), 'overall' (the whole run, or the middle stage); None for a name that is not a statistic."""
    if stat.endswith(VS_GREEDY):
        return stat[: -len(VS_GREEDY)]
    for prefix in ("p_", "cv_"):
        if stat.startswith(prefix):
            stage = stat[len(prefix):]
            return {"later": "final", "early": "early"}.get(stage, "overall")
    for q in sorted(QUANTITIES, key=len, reverse=True):
        if stat.startswith(q) and stat[len(q):] in WINDOWS:
            return stat[len(q):]
    return None



def statistics_legend() -> list[str]:
    """The statistics' names explained in a few lines (markdown list items), for the report."""
    return [
        "- `<quantity><window>`: the mean of a per-game quantity over a window of the run's evaluations; "
        "quantities: " + "; ".join(f"`{q or '(none)'}` {what}" for q, what in QUANTITIES.items()) + "; windows: "
        + "; ".join(f"`{w}` {span}" for w, span in WINDOWS.items()) + ".",
        "- `p_<stage>`: the cooperative capability P (paper eq. 12 with the square): the population std over the "
        "predators of each predator's mean return per game; stages `early`, `middle`, `later` (thirds of the "
        "run's evaluations after training) and `overall` (every evaluation after training).",
        "- `cv_<stage>`: the coefficient of variation of the predators' contribution shares over the stage: P "
        "divided by the predators' mean return per game, so scale-free (P grows with the rewards themselves).",
        f"- `<window>{VS_GREEDY}` (windows {', '.join(f'`{w}`' for w in RELATIVE_WINDOWS)}): the team return over "
        "the window divided by the scripted greedy predators' return against the same prey seed on the same "
        "games, per seed: a fraction of competent play, comparable across worlds whose prey differ.",
    ]


MARGIN_REL = 0.10
"""A plain comparison's margin: 10% of the larger |mean| of the two statistics."""
STRONG_MARGIN_REL = 0.25
"""A "far / much / clearly / excellent" comparison must clear 25% of the larger |mean|:
A at least 4/3 of B where both are positive."""
STRONG_WORDS = ("far", "much", "clear", "clearly", "excellent", "greatly", "huge", "crucial")
_STRONG_RE = re.compile(r"\b(" + "|".join(STRONG_WORDS) + r")\b", re.IGNORECASE)
TEST_KINDS = ("greater", "less", "similar", "near_zero")
# What a test is about: the early stage, the whole run, the final return (or the later period), a
# convergence (the final value reached, gradually), or a value the paper reports. Final and convergence
# tests need their variants' plateau first (plateau.py).
ABOUT = {
    "early": f"early: {WINDOWS['early']}",
    "overall": "overall: the whole run (the area under the ε=0 evaluation curve, or every evaluation after training)",
    "final": "final: the end of learning (the last two evaluations, or the later stage): needs a plateau",
    "convergence": "convergence: the value the curve settles at, reached gradually: needs a plateau and a visible decay",
    "value": "value: a number the paper reports, over the whole run",
}
NEEDS_PLATEAU = ("final", "convergence")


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
    across two statistics (``learns``: final vs initial) names only ``a``. With ``value``, B is that
    number (a value the paper reports) instead of a variant's statistic; the margin is then
    ``margin_rel`` times the larger of |mean A| and |value|.
    ``margin_rel`` defaults to ``MARGIN_REL``, or ``STRONG_MARGIN_REL`` with ``strong``.
    ``about`` (``ABOUT``) defaults to what the statistics read: ``final`` if either reads the end of
    the run, else ``early`` or ``overall``.
    """

    kind: str
    a: str
    stat_a: str
    b: str | None = None
    stat_b: str | None = None
    margin_rel: float | None = None
    margin_abs: float | None = None
    strong: bool = False
    value: float | None = None
    about: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in TEST_KINDS:
            raise ValueError(f"Test.kind {self.kind!r}: choose greater, less, similar or near_zero")
        for s in (self.stat_a, self.stat_b):
            if s is not None and s not in STATISTICS:
                raise ValueError(f"unknown statistic {s!r}; known: {', '.join(STATISTICS)}")
        if self.strong and self.kind not in ("greater", "less"):
            raise ValueError(f"Test.strong applies to greater/less tests, not {self.kind!r}")
        if self.about is not None and self.about not in ABOUT:
            raise ValueError(f"Test.about {self.about!r}: choose one of {', '.join(ABOUT)}")
        if self.value is not None and (self.b is not None or self.stat_b is not None or self.kind == "near_zero"):
            raise ValueError("a Test against a value names no variant or statistic B and is not near_zero")

    def reads(self) -> list[tuple[str, str]]:
        """(variant, statistic) of each side the test reads (one, against a value)."""
        return [(self.a, self.stat_a)] + ([] if self.value is not None else [(self.var_b, self.st_b)])

    @property
    def topic(self) -> str:
        """What the test is about (a key of ``ABOUT``)."""
        if self.about is not None:
            return self.about
        windows = {window_of(s) for _, s in self.reads()}
        return "final" if "final" in windows else "early" if "early" in windows else "overall"

    def end_variants(self) -> list[str]:
        """The variants whose end of learning the test reads (their final or later-stage statistic)."""
        return list(dict.fromkeys(v for v, s in self.reads() if window_of(s) == "final"))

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
                    self.margin_rel, self.margin_abs, self.strong, self.value, self.about)


@dataclass(frozen=True)
class Claim:
    """A statement of the paper (``quote``, verbatim), tested by ``tests`` (each judged on its own).

    ``reading`` says how the quote is read where that is not obvious from the tests (and defines
    "learning efficiency" where the quote uses it). A claim that cannot be tested has no tests and
    says why in ``untestable``.
    """

    quote: str
    tests: tuple[Test, ...] = ()
    reading: str = ""
    untestable: str = ""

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
