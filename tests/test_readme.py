"""The README's commands, files and names exist: its first two commands are the whole set-up."""

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TARGETS = set(re.findall(r"^([a-z][a-z-]*):", (ROOT / "Makefile").read_text(), re.M))


def _blocks(text: str):
    return re.findall(r"```[a-z]*\n(.*?)```", text, re.S)


def test_the_first_block_is_the_two_commands():
    section = README.split("## Two commands", 1)[1]
    commands = [line.split("#")[0].strip() for line in _blocks(section)[0].splitlines()]
    assert [c for c in commands if c] == ["make figures", "make test"]


def test_every_make_target_named_exists():
    named = set(re.findall(r"(?:^|[`\s])make ([a-z][a-z-]+)", README, re.M))
    assert named and named <= TARGETS, named - TARGETS


def test_every_module_run_exists():
    modules = set(re.findall(r"python -m (museum_lab(?:\.[a-z_]+)*)", README))
    missing = {m for m in modules if importlib.util.find_spec(m) is None}
    assert len(modules) > 5 and not missing, missing


def test_every_experiment_named_exists():
    named = set(re.findall(r"\+experiment=([a-z_]+)", README))
    have = {p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml")}
    assert named and named <= have, named - have


def test_every_repository_file_named_exists():
    """Paths in the prose (code blocks hold files a user is invited to create)."""
    prose = re.sub(r"```.*?```", "", README, flags=re.S)
    named = set(re.findall(r"`((?:docs|conf|museum_lab|examples|tests)/[\w./-]+\.(?:md|py|yaml))`", prose))
    missing = {p for p in named if not (ROOT / p).is_file()}
    assert len(named) > 5 and not missing, missing
