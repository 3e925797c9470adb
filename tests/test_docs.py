"""The docs a newcomer follows: their links lead somewhere, and the README's commands are real commands."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from pursuit_marl.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_relative_links_lead_to_files_of_the_repository(doc):
    for target in LINK.findall(doc.read_text()):
        if re.match(r"[a-z]+://|#|mailto:", target):
            continue
        path = (doc.parent / target.split("#")[0]).resolve()
        assert path.exists(), f"{doc.name} links to {target}, which is not in the repository"
        assert ROOT in path.parents, f"{doc.name} links to {target}, outside the repository"


# docs/environment.md still names ../paper/NOTES.md: its owner moves it to paper-notes.md; then add it here
NAMING = [ROOT / "README.md", ROOT / "docs" / "guide.md", ROOT / "docs" / "paper-notes.md", ROOT / "docs" / "environment.md",
          ROOT / "docs" / "env-api.md", ROOT / "docs" / "design.md"]
MD_NAME = re.compile(r"(?<![\w/.-])((?:\.\./|[\w-]+/)*[\w-]+\.md)\b")


@pytest.mark.parametrize("doc", NAMING, ids=lambda p: p.name)
def test_the_files_a_doc_names_exist(doc):
    """A page cited by name in the prose ("as corrected in NOTES.md") must exist, as a linked one must."""
    prose = re.sub(r"```.*?```|`[^`]*`", "", doc.read_text(), flags=re.S)  # commands name files they write
    for name in MD_NAME.findall(prose):
        assert (doc.parent / name).exists() or (ROOT / name).exists(), f"{doc.name} names {name}, which does not exist"


def readme_commands() -> list[list[str]]:
    """Every `pursuit-marl ...` command of the README's code blocks, continuation lines joined."""
    text = (ROOT / "README.md").read_text().replace("\\\n", " ")
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    lines = [re.sub(r"^([A-Z_]+=\S+ )+", "", line.split("#")[0].strip())  # environment settings before it
             for block in blocks for line in block.splitlines()]
    return [shlex.split(line)[1:] for line in lines if line.startswith(".venv/bin/pursuit-marl ")]


def test_the_readme_commands_parse_and_the_tour_keeps_off_the_shipped_report():
    commands = readme_commands()
    assert len(commands) >= 8
    parser = build_parser()
    for argv in commands:
        args = parser.parse_args(argv)  # exits (failing the test) on an option the CLI does not have
        if args.command == "report":
            assert not Path(args.out).parts[0] == "docs", f"the tour's report overwrites the shipped one: {argv}"


def test_the_tours_quick_train_command_is_the_demos_run():
    """The README states the time of its quick run from the demo's measured one: they must be one run."""
    from pursuit_marl.cli.demo import DEMO_CONFIG
    from pursuit_marl.training.config_options import config_from_args

    parser = build_parser()
    # the tour's first train command is the recipe's; the quick run is the first without one
    quick = [config_from_args(parser.parse_args(a)) for a in readme_commands()
             if a[0] == "train" and "--recipe" not in a][0]
    assert quick.replace(progress=DEMO_CONFIG.progress) == DEMO_CONFIG


def test_every_python_file_design_md_names_exists_and_every_module_is_named():
    """docs/design.md's layout names files that exist, and every module of the package is named there."""
    text = (ROOT / "docs" / "design.md").read_text()
    named = set(re.findall(r"(?<![\w/.-])([a-z_]\w*\.py)\b", text))
    everywhere = {p.name for p in ROOT.rglob("*.py") if ".venv" not in p.parts}
    assert not named - everywhere, f"design.md names {sorted(named - everywhere)}, which do not exist"
    modules = {p.name for p in (ROOT / "src" / "pursuit_marl").rglob("*.py") if p.name != "__init__.py"}
    assert not modules - named, f"design.md does not name {sorted(modules - named)}"


def test_the_output_the_guide_quotes_is_what_the_command_prints(capsys):
    """A doc's quoted output (a block marked ``docs-test``) is the command's output now, not an older version's."""
    text = (ROOT / "docs" / "guide.md").read_text()
    block = text.split("<!-- docs-test: evaluate-example -->", 1)[1].split("```", 2)[1].strip("\n")
    command, *expected = block.splitlines()
    assert command.startswith("$ pursuit-marl ")
    assert main(shlex.split(command)[2:]) == 0
    assert capsys.readouterr().out.splitlines() == expected
