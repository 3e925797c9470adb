"""The package's modules import one way: no module reaches, directly or through others, back to itself, and
the world (env/, devices.py) reaches no learner module.

Every import counts, at the top of a module or inside a function (a lazy import still ties the
two modules together). ``from . import sub`` counts as an import of ``sub``, not of the package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pursuit_marl

ROOT = Path(pursuit_marl.__file__).parent


def module_graph() -> dict[str, set[str]]:
    mods = {}
    for p in ROOT.rglob("*.py"):
        parts = p.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(p.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
                targets = subs if subs else [base]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "__import__" and node.args
                  and isinstance(node.args[0], ast.Constant)):
                targets = [node.args[0].value]
            graph[m].update(t for t in targets if t in mods and t != m and not m.startswith(t + "."))
    return graph


def test_no_import_cycles():
    graph = module_graph()
    assert len(graph) > 30 and any(graph.values()), "the graph must hold the package for the test to mean anything"
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append(path[path.index(n):] + [n] if n in path else [m, n])
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every module that ``start`` imports, directly or through others."""
    seen, todo = set(), [start]
    while todo:
        for n in graph[todo.pop()] - seen:
            seen.add(n)
            todo.append(n)
    return seen


def test_the_world_and_the_device_check_sit_below_the_learners():
    # the learners build on the world (its observations, its devices), never the other way round: a world
    # that imported a learner module would drag torch.nn and the learners' settings into every env user
    graph = module_graph()
    below = ["pursuit_marl.devices"] + sorted(m for m in graph if m == "pursuit_marl.env" or m.startswith("pursuit_marl.env."))
    assert len(below) > 10, "the world's modules must be in the graph for the test to mean anything"
    assert any(m.startswith("pursuit_marl.learners.") for m in graph), "the learners must be in the graph"
    wrong = {m: sorted(n for n in reachable(graph, m) if n == "pursuit_marl.learners" or n.startswith("pursuit_marl.learners."))
             for m in below}
    assert not any(wrong.values()), "imports of the learners below them: " + "; ".join(
        f"{m} -> {', '.join(ns)}" for m, ns in wrong.items() if ns)


def test_the_library_does_not_import_the_command_line():
    # the command line (pursuit_marl.cli) is built on the library; a library module that imported it would
    # tie users' code to argparse and the commands' printing. pursuit_marl/__main__.py is the program
    # `python -m pursuit_marl`, the command line itself, not a library module.
    graph = module_graph()
    cli = {m for m in graph if m == "pursuit_marl.cli" or m.startswith("pursuit_marl.cli.")}
    assert {"pursuit_marl.cli", "pursuit_marl.cli.parser"} <= cli, "the cli package must be in the graph"
    library = set(graph) - cli - {"pursuit_marl.__main__"}
    wrong = {m: sorted(graph[m] & cli) for m in sorted(library) if graph[m] & cli}
    assert not wrong, "library modules that import the command line: " + "; ".join(
        f"{m} -> {', '.join(ns)}" for m, ns in wrong.items())


EXPERIMENT_PACKAGES = ("specs", "running", "judging", "reporting")


def test_the_experiments_are_packages_by_concern_each_importing_only_those_before_it():
    # experiments/: the specs (what the experiments are) < running them < judging their claims < the report.
    # Every module sits in one of the four packages; none imports a package after its own.
    graph = module_graph()
    prefix = "pursuit_marl.experiments."
    modules = sorted(m for m in graph if m.startswith(prefix))
    assert len(modules) > 25, "the experiments' modules must be in the graph for the test to mean anything"
    loose = [m for m in modules if m.split(".")[2] not in EXPERIMENT_PACKAGES]
    assert not loose, "experiments modules outside the packages " + ", ".join(EXPERIMENT_PACKAGES) + ": " + ", ".join(loose)
    order = {p: i for i, p in enumerate(EXPERIMENT_PACKAGES)}
    wrong = [f"{m} -> {n}" for m in modules for n in sorted(graph[m])
             if n.startswith(prefix) and order[n.split(".")[2]] > order[m.split(".")[2]]]
    assert not wrong, "experiments imports against the order specs < running < judging < reporting: " + "; ".join(wrong)
