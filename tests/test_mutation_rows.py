"""The mutation check's row update (``--only NAME --update-rows``, magbots/bench/mutation.py):
re-running a few mutations replaces their rows in the documented table, adds the new ones in
the order of MUTATIONS, keeps every other row and recounts the whole table. No subprocess."""

from __future__ import annotations

from magbots.bench import mutation

BY_NAME = {m.name: m for m in mutation.MUTATIONS}


def _outcome(name: str, status: str, caught_by: tuple[str, ...] = ()) -> mutation.Outcome:
    return mutation.Outcome(BY_NAME[name], status, list(caught_by))


def test_update_rows_replaces_adds_in_order_and_recounts(tmp_path):
    first = [_outcome("reward sign flipped", "caught", ("tests/test_envs.py::t",)),
             _outcome("A fold stiffness x1.1", "NOT CAUGHT"),
             _outcome(mutation.NO_OP, "control ok")]
    body = mutation.table(first, "Title (1 s):")
    assert "1 of 2 mutations caught." in body
    rerun = [_outcome("A fold stiffness x1.1", "caught", ("tests/test_joint_derivation.py::t",)),
             _outcome("fitted A fold stiffness x1.1", "NOT CAUGHT")]
    merged = mutation.merge_rows(body, rerun, "Rows re-run: the A folds.")
    rows = [line for line in merged.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [r.split(" | ")[0][2:] for r in rows] == [
        "reward sign flipped", "A fold stiffness x1.1", "fitted A fold stiffness x1.1", mutation.NO_OP]
    assert "test_joint_derivation::t | caught |" in rows[1]
    assert rows[2].endswith("| nothing | NOT CAUGHT |")
    assert merged.startswith("Title (1 s):")
    assert "2 of 3 mutations caught." in merged and "1 of 2" not in merged
    assert merged.endswith("Rows re-run: the A folds.")

    doc = tmp_path / "mutation.md"
    doc.write_text("prose\n\n<!-- mutation:after -->\n" + body + "\n<!-- /mutation:after -->\ntail\n")
    assert mutation.read_section(doc, "after") == body
    assert mutation.read_section(doc, "before") is None
