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
#: one fast test that types g = 9.81 literally (tests/test_fluid.py)
TARGET = "tests/test_fluid.py::test_swimmer_scenes_build_exactly_their_effects[frog-swimmer]"


def _named(name: str) -> mutation.Mutation:
    return next(m for m in mutation.MUTATIONS if m.name == name)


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
    gravity = dataclasses.replace(_named("gravity x1.1"), tests=(TARGET,))
    caught = mutation.run_mutation(gravity, REPO, timeout_s=300)
    assert caught.status == "caught" and caught.caught_by == [TARGET], caught
    control = dataclasses.replace(_named(mutation.NO_OP), tests=(TARGET,))
    quiet = mutation.run_mutation(control, REPO, timeout_s=300)
    assert quiet.status == "control ok" and quiet.caught_by == [] and quiet.ran == 1, quiet
    stale = dataclasses.replace(gravity, pattern=r"^NO SUCH LINE$")
    assert mutation.run_mutation(stale, REPO, timeout_s=300).status == "stale patch"

    doc = tmp_path / "mutation.md"
    doc.write_text("# Mutation check\n\nprose stays\n\n"
                   "<!-- mutation:after -->\nold\n<!-- /mutation:after -->\ntail\n")
    mutation.write_section(doc, "after", mutation.table([caught, quiet], "Title:"))
    text = doc.read_text()
    assert "prose stays" in text and text.endswith("tail\n") and "old" not in text
    assert "| gravity x1.1 | standard gravity | test_fluid::test_swimmer_scenes_build_exactly" in text
    assert "1 of 1 mutations caught." in text
