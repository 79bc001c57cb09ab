"""No text in the repository cites files a user of flowrl does not have.

flowrl was written from material that does not ship with it: specifications of the authors' code, style guides and
an issue tracker. A citation such as a section of such a specification, a numbered bug or an issue number cannot be
followed by a reader; the fact itself belongs in the text, or a link to the ledger of departures from the paper
and the authors' code, docs/fidelity.md. This test scans every text file of the checkout for the citation forms
that were used.
"""

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".xml", ".txt", ".cfg", ".ini", ".json", ".sh"}
SKIPPED_DIRS = {".git", ".venv", ".ci-venv", "outputs", "data", "multirun", "wandb", "__pycache__", ".pytest_cache",
                "build", "dist"}
"""Generated or installed trees (git-ignored), not the repository's own text."""

CITATIONS = {
    "a path into the specifications": r"\bspec/",
    "a section or item of a specification": r"(?i:\bspec(?:'s)?\s*(?:§|bugs?\s*\d|items?\s*\d))",
    "a specification file": r"\b(?:agent|envs)\.md\b",
    "a guide": r"\bguides/|\b(?:perf_cpu|house_style)\b|(?i:\bthe\s+(?:perf(?:ormance)?|style|torchrl)\s+guide)",
    "the shared material folder": r"(?:\.\./|/work/)shared\b|\bshared/(?:spec|guides|paper)",
    "an issue number": r"(?i:\bissues?\s*#?\s*\d+)",
    "an unnamed issue": r"(?i:\b(?:the|this|that)\s+issue(?:'s)?\b)",
    "a numbered bug of an outside list": r"(?i:\bbugs?\s+\d+)",
    "an item of an outside list": r"§\s*\d+(?:\.\d+)?\s+items?\s+\d+",
}
PATTERN = re.compile("|".join(f"(?:{p})" for p in CITATIONS.values()))


def repository_text_files() -> list[Path]:
    files = []
    for folder, dirs, names in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIPPED_DIRS and not d.endswith(".egg-info")]  # prune, do not descend
        files += [Path(folder) / name for name in names if Path(name).suffix in TEXT_SUFFIXES]
    return sorted(path for path in files if path != Path(__file__).resolve())


def citations_in(text: str) -> list[tuple[int, str]]:
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1) if PATTERN.search(line)]


def test_the_scan_sees_the_repository():
    names = {p.relative_to(ROOT).as_posix() for p in repository_text_files()}
    assert {"README.md", "docs/fidelity.md", "flowrl/ppo_loss.py", "flowrl/conf/ppo.yaml", "flowrl/envs/hopper.xml"} <= names


@pytest.mark.parametrize("line", [
    "(spec/agent.md §4.1)", "Faithful quirks (spec §9): bug 2", "see envs.md", "(guides/perf_cpu.md)",
    "the 10x target of issue #2", "CPU reproduction (issue 7)", "The issue's targets", "spec bug 10",
    "(§9 item 5)", "../shared/spec", "Spec §2.2: disk", "the perf guide's prototype", "as the style guide says",
])
def test_each_citation_form_is_caught(line):
    assert citations_in(line), line


@pytest.mark.parametrize("line", [
    "(docs/fidelity.md ENV2)", "the observation spec is unbounded", "paper §4.2", "Table S2",
    "transform_observation_spec(observation_spec)", "the shared trunk", "bench/README.md",
])
def test_ordinary_text_is_not_a_citation(line):
    assert not citations_in(line), line


def test_no_file_cites_material_outside_the_repository():
    found = []
    for path in repository_text_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        found += [f"{path.relative_to(ROOT)}:{n}: {line[:100]}" for n, line in citations_in(text)]
    assert not found, ("cite the fact itself or docs/fidelity.md instead of files users do not have:\n"
                       + "\n".join(found))
