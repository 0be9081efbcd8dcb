"""Design studies (magbots.study, `magbots study`): the same table on every backend, resume
after an interrupt without losing or repeating a design, failures recorded with their
error, constraints, the Pareto front, and one-line errors for a bad study file."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from magbots.cli import main
from magbots.errors import SceneError
from magbots.study import load_study, run_study
from magbots.study.report import pareto_front
from magbots.study.table import ResultsTable

ROOT = Path(__file__).resolve().parents[1]

# Cheap designs: the clamped cantilever at the fast preset solves by Newton in about 1 ms.
TINY = """
[study]
name = "tiny"
scene = "cantilever"
evaluate = "static"
preset = "fast"
sampler = "{sampler}"
{extra}
constraints = ["field_mT <= 12", "amplitude_mm >= 0.5"]
[parameters]
field_mT = {{ low = 2.0, high = 14.0, steps = 4 }}
"structure.cell.length_mm" = [10.0, 15.0, -1.0]
[objectives]
amplitude_mm = "maximize"
strain_energy_mJ = "minimize"
"""


def tiny(tmp_path: Path, sampler: str = "grid", extra: str = "") -> Path:
    p = tmp_path / f"tiny-{sampler}.toml"
    p.write_text(TINY.format(sampler=sampler, extra=extra))
    return p


def table(rows):
    """The comparable table: every column but the measured wall time."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_grid_study_rows_failures_and_constraints(tmp_path):
    spec = load_study(tiny(tmp_path))
    assert spec.name == "tiny" and spec.kind == "static" and spec.size() == 12
    out = run_study(spec, tmp_path / "serial", workers=1, pictures=0)
    rows = out.rows
    assert [r["id"] for r in rows] == list(range(12))  # 4 fields x 3 lengths, in grid order
    by = {(r["field_mT"], r["structure.cell.length_mm"]): r for r in rows}
    # an invalid design is a row with its error, not a hole in the table
    bad = by[(2.0, -1.0)]
    assert bad["status"] == "error" and "length_mm" in bad["error"] and bad["feasible"] is False
    # a design constraint on a parameter: not run, said why
    skipped = by[(14.0, 10.0)]
    assert skipped["status"] == "skipped" and "field_mT <= 12" in skipped["error"]
    # a metric constraint: run, but infeasible
    weak = by[(2.0, 10.0)]
    assert weak["status"] == "ok" and weak["amplitude_mm"] < 0.5 and weak["feasible"] is False
    ok = by[(10.0, 15.0)]
    assert ok["status"] == "ok" and ok["feasible"] and ok["amplitude_mm"] > by[(6.0, 15.0)]["amplitude_mm"]
    # the Pareto front: feasible, and no feasible design is better in both objectives
    front = pareto_front(rows, spec.objectives)
    assert front and all(r["feasible"] for r in front)
    for f in front:
        assert not any(
            r["feasible"]
            and r["amplitude_mm"] > f["amplitude_mm"]
            and r["strain_energy_mJ"] < f["strain_energy_mJ"]
            for r in rows
        )
    assert {"results", "plot", "summary"} <= set(out.files)
    assert len(out.failed) == 3  # the three designs of the invalid length


def test_local_pool_gives_the_same_table_and_resumes(tmp_path):
    spec = load_study(tiny(tmp_path))
    reference = run_study(spec, tmp_path / "ref", workers=1, pictures=0)
    out_dir = tmp_path / "pool"
    first = run_study(spec, out_dir, workers=2, max_evals=5, pictures=0)
    assert first.ran == 5
    # an interrupt in the middle of a write leaves a line without its newline: dropped on resume
    with (out_dir / "results.csv").open("a") as f:
        f.write("5,10.0,15.0,0.12")
    second = run_study(spec, out_dir, workers=2, pictures=1)
    assert second.ran == 12 - 5  # nothing repeated, nothing lost
    assert table(second.rows) == table(reference.rows)
    lines = (out_dir / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 12 and len({line.split(",")[0] for line in lines[1:]}) == 12
    assert len(second.files["pictures"]) == 1 and Path(second.files["pictures"][0]).stat().st_size > 1000
    third = run_study(spec, out_dir, workers=2, pictures=0)
    assert third.ran == 0 and table(third.rows) == table(reference.rows)


def test_optimizer_study_is_the_same_on_any_pool(tmp_path):
    pytest.importorskip("optuna")
    spec = load_study(tiny(tmp_path, "random", "trials = 6\nbatch = 3\nseed = 1"))
    a = run_study(spec, tmp_path / "a", workers=1, pictures=0)
    b = run_study(spec, tmp_path / "b", workers=2, pictures=0)
    assert len(a.rows) == 6 and table(a.rows) == table(b.rows)
    # resumed in the middle of a round: every earlier row kept, the study completed
    c = run_study(spec, tmp_path / "c", workers=1, max_evals=4, pictures=0)
    assert c.ran == 4
    c2 = run_study(spec, tmp_path / "c", workers=1, pictures=0)
    assert c2.ran == 2 and table(c2.rows)[:4] == table(a.rows)[:4]


def test_ray_backend_gives_the_same_table(tmp_path):
    ray = pytest.importorskip("ray")
    spec = load_study(tiny(tmp_path))
    reference = run_study(spec, tmp_path / "ref", workers=1, pictures=0)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        out = run_study(spec, tmp_path / "ray", backend="ray", pictures=0)
    finally:
        ray.shutdown()
    assert out.backend.startswith("ray")
    assert table(out.rows) == table(reference.rows)


def test_results_file_of_another_study_is_refused(tmp_path):
    spec = load_study(tiny(tmp_path))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "results.csv").write_text("id,x,status\n0,1,ok\n")
    with pytest.raises(ValueError, match="use another --out"):
        run_study(spec, tmp_path / "other", workers=1, pictures=0)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('evaluate = "static"', 'evaluate = "fly"'), "study.evaluate = 'fly'"),
        (('amplitude_mm = "maximize"', 'height_mm = "maximize"'), "objectives.height_mm"),
        (("field_mT = {", "fieldmT = {"), "parameters.fieldmT"),
        (('"structure.cell.length_mm"', '"structure.cell.lenght_mm"'), "lenght_mm"),
        (("field_mT <= 12", "field_mT <== 12"), "study.constraints"),
        (("steps = 4", "steps = 0"), "steps = 0"),
        (('name = "tiny"', 'name = "../up"'), "study.name"),
    ],
)
def test_bad_study_files_give_one_line(tmp_path, edit, message):
    p = tiny(tmp_path)
    p.write_text(p.read_text().replace(*edit))
    with pytest.raises(SceneError, match=message.replace("(", r"\(").replace(".", r"\.")):
        load_study(p)


def test_cli_runs_the_example_study_and_exit_codes(tmp_path, capsys):
    """`magbots study` on a study from studies/, capped, and its exit codes."""
    code = main(
        [
            "study",
            str(ROOT / "studies" / "cantilever.toml"),
            "--max-evals",
            "3",
            "--workers",
            "1",
            "--out",
            str(tmp_path / "s"),
            "--pictures",
            "0",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "3 designs" in out and "wrote" in out
    with (tmp_path / "s" / "results.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 3
    assert main(["study", str(tmp_path / "missing.toml")]) == 2
    bad = tiny(tmp_path)
    assert main(["study", str(bad), "--workers", "1", "--out", str(tmp_path / "t"), "--pictures", "0"]) == 1


def test_every_example_study_loads():
    files = sorted((ROOT / "studies").glob("*.toml"))
    assert any(f.name == "crawler.toml" for f in files)
    for f in files:
        spec = load_study(f)
        assert spec.size() >= 1 and spec.name == f.stem


def test_header_then_rows_round_trip(tmp_path):
    t = ResultsTable(tmp_path / "r.csv", ["id", "a", "feasible", "status", "error", "warnings", "wall_s"])
    t.ensure_header()
    row = {
        "id": 0,
        "a": 0.1 + 0.2,
        "feasible": True,
        "status": "ok",
        "error": 'x, "y"',
        "warnings": 0,
        "wall_s": 1.5,
    }
    t.append(row)
    assert t.read() == [row]
