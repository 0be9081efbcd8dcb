"""The Python API (magbots.api): its results are the CLI's JSON contract, its docstring
examples run, and designs built in code go through the same validation as scene files."""

from __future__ import annotations

import doctest
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import magbots
from magbots import api, results
from magbots.cli import main
from magbots.errors import InputError, SceneError

ROOT = Path(__file__).resolve().parents[1]


def cli_json(capsys, argv: list[str]) -> dict:
    code = main(argv)
    out = json.loads(capsys.readouterr().out)
    return {"code": code, "out": out}


def without_wall_time(obj):
    """The contract minus the wall time of each solve, which is measured, not computed."""
    if isinstance(obj, dict):
        return {k: without_wall_time(v) for k, v in obj.items() if k != "wall_s"}
    if isinstance(obj, list):
        return [without_wall_time(v) for v in obj]
    return obj


def test_static_to_dict_is_the_cli_json(capsys):
    cli = cli_json(capsys, ["static", "two-cell-a", "--field-mt", "-5", "--preset", "fast", "--json"])
    point = magbots.static("two-cell-a", field_mT=-5, preset="fast")
    assert cli["code"] == 0
    d = point.to_dict()
    assert set(d) == set(cli["out"])  # the same keys, exactly
    assert without_wall_time(d) == without_wall_time(cli["out"])
    assert isinstance(d["wall_s"], float) and d["wall_s"] >= 0
    # the typed attributes are the dict's values
    assert point.amplitude_mm == d["amplitude_mm"] and point.mode == d["mode"]
    assert point.shape_mm.tolist() == d["shape_mm"]
    assert point.strain_energy_mJ == d["strain_energy_mJ"]


def test_sweep_to_dict_is_the_cli_json(capsys):
    argv = ["sweep", "cantilever", "--from-mt", "0", "--to-mt", "20", "--steps", "2", "--preset", "fast"]
    cli = cli_json(capsys, [*argv, "--json"])
    s = magbots.sweep("cantilever", from_mT=0, to_mT=20, steps=2, preset="fast")
    assert without_wall_time(s.to_dict()) == without_wall_time(cli["out"])
    assert [p.field_mT for p in s.points] == [0.0, 10.0, 20.0]
    assert s.amplitude_mm.tolist() == [p["amplitude_mm"] for p in cli["out"]["points"]]


def test_a_ring_sweep_gives_its_area_ratios_and_snaps(capsys):
    """A ring's sweep: area_ratio and snapped are the JSON's values, point by point; a
    chain's area ratio is None (NaN in the array)."""
    argv = ["sweep", "ring-outside", "--from-mt", "-10", "--to-mt", "10", "--steps", "2", "--preset", "fast"]
    cli = cli_json(capsys, [*argv, "--json"])
    s = magbots.sweep("ring-outside", from_mT=-10, to_mT=10, steps=2, preset="fast")
    points = cli["out"]["points"]
    assert s.area_ratio.tolist() == [p["area_ratio"] for p in points]
    assert [p.area_ratio for p in s.points] == [p["area_ratio"] for p in points]
    assert s.snapped.tolist() == [p["snapped"] for p in points]
    assert s.area_ratio[0] < 0.9 < s.area_ratio[1] < 1.1  # the star closes the ring
    chain = magbots.static("two-cell-a", field_mT=-5, preset="fast")
    assert chain.area_ratio is None and not chain.snapped
    assert np.isnan(magbots.sweep("cantilever", 0, 10, 1, preset="fast").area_ratio).all()


def test_crawl_to_dict_is_the_cli_json(capsys):
    cli = cli_json(
        capsys, ["crawl", "crawler", "--peak-mt", "28", "--cycles", "1", "--preset", "fast", "--json"]
    )
    r = magbots.crawl("crawler", peak_mT=28, cycles=1, preset="fast")
    assert r.to_dict() == cli["out"]  # dynamics repeat exactly at a preset's timestep
    assert r.strain_per_cycle == cli["out"]["strain_per_cycle"]


def test_swim_to_dict_is_the_cli_json(capsys):
    cli = cli_json(capsys, ["swim", "frog-swimmer", "--cycles", "1", "--preset", "fast", "--json"])
    r = magbots.swim("frog-swimmer", cycles=1, preset="fast")
    assert r.to_dict() == cli["out"]
    assert set(r.phase_velocity_mm_s) == {"negative_thrust", "positive_thrust", "glide"}


def test_options_reach_the_solver():
    """Keyword options pass through to StaticSolver.solve: a loose tolerance is felt."""
    tight = magbots.static("two-cell-s", field_mT=8, preset="fast")
    loose = magbots.static("two-cell-s", field_mT=8, preset="fast", max_steps=3)
    assert tight.converged and not loose.converged
    assert any("did not converge" in w for w in loose.warnings)


def test_design_in_code_matches_the_same_design_from_toml(tmp_path):
    toml = tmp_path / "pair.toml"
    toml.write_text(
        'name = "pair"\n[structure]\ncells = 2\njoints = "A"\nsides = "+"\n'
        '[arena]\nsupport = "clamped"\n[effects]\nnames = ["magnetic-torque"]\n'
    )
    scene = magbots.Scene(
        name="pair",
        description="",
        structure=magbots.chain(cells=2, joints="A", sides="+"),
        arena=magbots.Arena(support="clamped"),
        effects=frozenset({"magnetic-torque"}),
    )
    a = magbots.static(scene, field_mT=6, preset="fast").to_dict()
    b = magbots.static(str(toml), field_mT=6, preset="fast").to_dict()
    assert without_wall_time(a) == without_wall_time(b)


def test_bad_designs_give_one_clear_error():
    with pytest.raises(SceneError, match=r"structure\.joints = 'S-X' is invalid"):
        magbots.chain(cells=3, joints="S-X")
    s = magbots.chain(cells=2)
    with pytest.raises(InputError, match="magnets"):
        magbots.static(magbots.Scene("x", "", s, effects=frozenset({"magnetic-torque", "magnets"})), 1)
    with pytest.raises(InputError, match="field_mT"):
        magbots.static("cantilever", field_mT=math.nan)
    with pytest.raises(InputError, match="steps"):
        magbots.sweep("cantilever", 0, 1, steps=0)
    with pytest.raises(InputError, match="peak_mT"):
        magbots.crawl("crawler", peak_mT=-3)


def test_results_are_read_only_values():
    p = magbots.static("cantilever", field_mT=3, preset="fast")
    d = p.to_dict()
    d["scene"] = "changed"
    assert p.scene == "cantilever" and p["scene"] == "cantilever"
    assert p == results.StaticPoint(p.to_dict())
    assert "StaticPoint(scene='cantilever'" in repr(p)


def test_plots_draw_the_data():
    import matplotlib

    matplotlib.use("Agg")
    p = magbots.static("cantilever", field_mT=5, preset="fast")
    ax = p.plot()
    x, z = ax.lines[0].get_data()
    assert list(x) == p.shape_mm[:, 0].tolist() and list(z) == p.shape_mm[:, 1].tolist()
    s = results.points_of([p.to_dict(), p.to_dict()])
    assert len(s.plot().lines) == 1


@pytest.mark.parametrize("module", [magbots, api, results])
def test_docstring_examples_run(module):
    """The examples in the API's docstrings are doctests: they run as written."""
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS, verbose=False)
    assert failures == 0
    assert module is results or tried > 0


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's Python block runs as written (from a fresh clone: no files needed; it
    writes its plot into the working folder, here a temporary one)."""
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README.md has no ```python block"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
