"""The FE reference as the fine end of ``magbots bench accuracy --with-fe`` (issue 9, item 6)
and ``bench fidelity``'s continuation (the FE and the reduced model warm-started along a
sweep).

Protects: the FE cantilever the bench compares against is the reduced model's beam (its
small-deflection answer within 2 % of beam theory with the bilayer EI, the same exact
reference the reduced model's rows use), each preset's error against the FE is computed
from the two answers (recomputed here), and an FE solve past its wall-clock budget is
flagged, not returned as an answer."""

from __future__ import annotations

import pytest

pytest.importorskip("skfem")

from magbots.bench import accuracy_fe
from magbots.bench.fidelity import _outward
from magbots.cli import main
from magbots.presets import PRESETS


def test_fe_end_of_the_accuracy_bench_quick():
    result = accuracy_fe.run_fe_end(quick=True)
    rows = {r["problem"]: r for r in result["rows"]}
    assert set(rows) == {"cantilever-small", "cantilever-large"}
    small = rows["cantilever-small"]
    assert small["fe"]["converged"] and small["fe"]["fe_vs_exact"] < 0.02
    for name in PRESETS:
        p = small["presets"][name]
        fe = small["fe"]
        expected = max(abs(p["tip_angle_rad"] / fe["tip_angle_rad"] - 1),
                       abs(p["tip_z_m"] / fe["tip_z_m"] - 1))
        assert p["error_vs_fe"] == pytest.approx(expected, rel=1e-12)
        assert p["fe_over_preset_wall"] > 1.0  # the FE costs more than any preset's solve
    # the thick cell at 50 mT: the continuum departs from the elastica by a few %, not more
    assert 0.005 < rows["cantilever-large"]["fe"]["fe_vs_exact"] < 0.05
    assert "cantilever-small" in accuracy_fe.table(result)


def test_fe_past_its_time_budget_is_not_an_answer():
    fe = accuracy_fe.fe_cantilever(0.05, time_limit_s=1e-6)
    assert fe["converged"] is False and fe["tip_angle_rad"] is None
    assert any("wall-clock limit" in w for w in fe["warnings"])


def test_fidelity_paths_go_outward_from_zero():
    assert _outward((-30.0, -10.0, 10.0, 30.0)) == [[10.0, 30.0], [-10.0, -30.0]]
    assert _outward((10.0, -10.0, -150.0)) == [[10.0], [-10.0, -150.0]]


def test_with_fe_only_with_bench_accuracy(capsys):
    assert main(["bench", "speed", "--with-fe"]) == 2
    err = capsys.readouterr().err
    assert "--with-fe" in err and "accuracy" in err


def test_fidelity_table_marks_unfinished_fe_rows():
    from magbots.bench.fidelity import _cell

    done = {"converged": True, "amplitude_mm": 8.458, "mode": "sinusoid", "film_mJ": 0.0133,
            "cells_mJ": 0.139}
    assert _cell(done).startswith("8.458, sinusoid")
    budget = {"converged": False, "wall_s": 480.2, "warnings": ["wall-clock limit of 480 s reached at 0.39"]}
    assert _cell(budget) == "not finished in 480 s (budget)"
    assert _cell({"converged": False, "wall_s": 3.0, "warnings": ["line search failed"]}) == "not converged"


def test_fidelity_plot_is_written(tmp_path):
    from magbots.bench.fidelity import plot

    def m(a, ok=True):
        return {"amplitude_mm": a, "converged": ok}

    rows = [{"scene": "four-cell-sss", "variant": v, "field_mT": b, "reduced": m(10.0),
             "reduced_fe_joints": m(13.9), "fe": m(14.5, b > 0)}
            for v in ("as-is", "turned-over") for b in (-10.0, 10.0)]
    out = tmp_path / "fidelity.png"
    plot({"rows": rows}, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
