"""docs/fidelity.md stays linked to the code: every test a row names exists, every entry id cited in the repository
is a row of the ledger, and no two rows share an id."""

import re

from test_no_outside_references import ROOT, repository_text_files

LEDGER = ROOT / "docs" / "fidelity.md"
ROW_ID = re.compile(r"^\| ([A-Z]{2,3}\d+) \|", re.MULTILINE)
TEST_REF = re.compile(r"`((?:[\w/]+\.py)?)::(\w+)`")
CITED_ID = re.compile(r"docs/fidelity\.md,? ((?:[A-Z]{2,3}\d+(?:-\d+)?(?:, )?)+)")


def ledger_ids() -> list[str]:
    return ROW_ID.findall(LEDGER.read_text())


def test_ids_are_unique_and_cover_every_area():
    ids = ledger_ids()
    assert len(ids) == len(set(ids))
    assert {re.sub(r"\d+", "", i) for i in ids} == {"ENV", "RND", "IN", "NET", "TFN", "PPO", "NRM", "EXP"}


def test_every_test_a_row_names_exists():
    """``file::test`` names a test under tests/; a bare ``::test`` is in the file named last."""
    missing, last = [], None
    for path, name in TEST_REF.findall(LEDGER.read_text()):
        last = path or last
        source = (ROOT / "tests" / last).read_text() if (ROOT / "tests" / last).exists() else ""
        if not re.search(rf"^def {name}\(", source, re.MULTILINE):
            missing.append(f"{last}::{name}")
    assert not missing, f"docs/fidelity.md names tests that do not exist: {missing}"


def test_every_cited_entry_is_in_the_ledger():
    ids, unknown = set(ledger_ids()), []
    for path in repository_text_files():
        for group in CITED_ID.findall(path.read_text(encoding="utf-8", errors="replace")):
            for cited in re.findall(r"[A-Z]{2,3}\d+", group):
                if cited not in ids:
                    unknown.append(f"{path.relative_to(ROOT)}: {cited}")
    assert not unknown, f"citations of ledger entries that docs/fidelity.md does not have: {unknown}"
