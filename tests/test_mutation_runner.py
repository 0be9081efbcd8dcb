"""The mutation check's runner (magbots/bench/mutation.py) works: a real mutation is caught
by the test aimed at it, the no-op control is reported as not caught, a patch that no longer
applies is reported as stale, and the table lands in its section of the document. Two short
pytest subprocesses (a few seconds each); the full check is `python -m magbots.bench.mutation`
(docs/mutation.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from magbots.bench import mutation

REPO = Path(__file__).resolve().parents[1]
#: a fast test (numpy and scipy only) against literal hand values of the paper's Eq. (2)
TARGET = "tests/test_theory.py::test_eq1_eq2_at_paper_values_against_hand_computation"
#: a mutation of Eq. (2) that TARGET must catch, v_fold = 4 a b^3 Bn -> 4.4 a b^3 Bn
EQ2 = mutation.Mutation("Eq. 2 x1.1", "magbots/theory.py", r"return _out\(4\.0 \* a \* b\*\*3",
                        (TARGET,), "the paper's fold law", replacement=r"return _out(4.4 * a * b**3")
#: the no-op control of the mutation list, aimed at the same test
CONTROL = mutation.Mutation(mutation.NO_OP, "magbots/theory.py", r"^(from __future__ import annotations)$",
                            (TARGET,), "a comment added", replacement=r"\1  # no-op")


def test_every_mutation_applies_to_this_checkout(tmp_path):
    root = mutation.copy_repo(REPO, tmp_path / "repo")
    names = [m.name for m in mutation.MUTATIONS]
    assert len(names) == len(set(names))
    for m in mutation.MUTATIONS:  # each patch matches exactly once and changes the file
        m.apply(root)
        for test in m.tests:
            assert (root / test.split("::")[0]).is_file(), (m.name, test)


@pytest.mark.mutation_runner
def test_a_mutation_is_caught_and_the_control_is_not(tmp_path):
    caught = mutation.run_mutation(EQ2, REPO, timeout_s=300)
    assert caught.status == "caught" and caught.caught_by == [TARGET], caught
    quiet = mutation.run_mutation(CONTROL, REPO, timeout_s=300)
    assert quiet.status == "control ok" and quiet.caught_by == [] and quiet.ran == 1, quiet
    stale = dataclasses.replace(EQ2, pattern=r"^NO SUCH LINE$")
    assert mutation.run_mutation(stale, REPO, timeout_s=300).status == "stale patch"

    doc = tmp_path / "mutation.md"
    doc.write_text("# Mutation check\n\nprose stays\n\n"
                   "<!-- mutation:after -->\nSTALE TEXT\n<!-- /mutation:after -->\ntail\n")
    mutation.write_section(doc, "after", mutation.table([caught, quiet], "Title:"))
    text = doc.read_text()
    assert "prose stays" in text and text.endswith("tail\n") and "STALE TEXT" not in text
    assert "| Eq. 2 x1.1 | the paper's fold law | test_theory::test_eq1_eq2_at_paper_values" in text
    assert "1 of 1 mutations caught." in text
