"""``magbots bench locomotion``: the A fold stiffness the paper's crawler calls for (issue 9,
item 5). The quick run's two fold stiffnesses are the two joint models' own values."""

from __future__ import annotations

import json

import pytest

from magbots import cli
from magbots.bench import locomotion as loco
from magbots.scene import load_scene


@pytest.fixture(scope="module")
def quick():
    return loco.run_locomotion(quick=True)


def _row(result, scene, fold, reverse=False):
    (row,) = [r for r in result["fold_rows"]
              if r["scene"] == scene and r["fold_Nm_per_rad"] == fold and r["reverse"] == reverse]
    return row


def test_the_fold_override_changes_only_the_a_joints():
    scene = load_scene("crawler")
    changed = loco.with_fold_stiffness(scene, 3.0e-5)
    assert [j.fold_stiffness_Nm_per_rad for j in changed.structure.joints] == [3.0e-5] * 3
    assert changed.arena == scene.arena and changed.effects == scene.effects
    assert loco.with_friction(scene, 0.4).arena.substrate_friction == 0.4


def test_the_fitted_fold_reproduces_the_paper_crawl_and_the_fe_fold_does_not(quick):
    fitted = _row(quick, "crawler", quick["fitted_fold_Nm_per_rad"])
    fe = _row(quick, "crawler", quick["fe_fold_Nm_per_rad"])
    # SPEC 2.3: 10 % per cycle at 28 mT; the fitted crawler repeats every cycle
    assert loco.PAPER_BAND[0] <= fitted["mean_pct"] <= loco.PAPER_BAND[1]
    assert fitted["sd_pct"] < 0.05 and fitted["paper_crawl"] is True
    assert fe["paper_crawl"] is False and fe["completed"]
    assert quick["paper_fold_interval_Nm_per_rad"] == [quick["fitted_fold_Nm_per_rad"]] * 2
    assert quick["fe_refit_reproduces_paper"] is False
    # the paper gives the dual crawler no number: no verdict
    assert _row(quick, "dual-crawler", quick["fe_fold_Nm_per_rad"], True)["paper_crawl"] is None


def test_every_cycle_is_reported_and_the_mean_skips_the_first(quick):
    row = _row(quick, "crawler", quick["fe_fold_Nm_per_rad"])
    assert len(row["strain_each_cycle_pct"]) == quick["cycles"] == 3
    assert row["mean_pct"] == pytest.approx(sum(row["strain_each_cycle_pct"][1:]) / 2, rel=1e-12)


def test_the_interval_spans_only_paper_crawls():
    rows = [{"fold_Nm_per_rad": k, "paper_crawl": ok} for k, ok in
            ((1e-5, False), (1e-4, True), (2e-4, True), (4e-4, False), (5e-4, None))]
    assert loco.paper_interval(rows) == [1e-4, 2e-4]
    assert loco.paper_interval(rows[:1]) is None


def test_table_and_plot(quick, tmp_path):
    text = loco.table(quick)
    assert "paper's crawl" in text and "FE value" in text
    loco.plot(quick, tmp_path / "loco.png")
    assert (tmp_path / "loco.png").stat().st_size > 1000


def test_cli_quick_json(capsys):
    assert cli.main(["bench", "locomotion", "--quick", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"fold_rows", "refit_rows", "peak_rows", "paper_fold_interval_Nm_per_rad",
            "fe_refit_reproduces_paper", "fe_fold_Nm_per_rad", "fitted_fold_Nm_per_rad"} <= set(out)
