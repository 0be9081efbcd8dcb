"""The study loop: which designs still need running, where they run, what is written.

A grid runs its designs in grid order (``id`` = the index in the grid); an optimizer runs
rounds of ``batch`` designs asked of a seeded optuna sampler and told back in trial order
(``id`` = the trial number). Either way the finished rows, sorted by ``id``, are the same
whichever backend ran them and however many workers it had: only ``wall_s`` differs.

Resume: a design whose row is already in ``DIR/results.csv`` is not run again (an
optimizer is first told every row already there, then asks on).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from magbots.errors import InputError
from magbots.io import atomic_write_json
from magbots.study.backends import make_backend
from magbots.study.report import best, pareto_front, plot_objectives, render_design
from magbots.study.space import grid_designs
from magbots.study.spec import StudySpec
from magbots.study.table import ResultsTable, columns_for

RESULTS = "results.csv"
SUMMARY = "summary.json"
PLOT = "objectives.png"


@dataclass
class StudyOutcome:
    """What a study run leaves: every row (sorted by id), the best designs, the Pareto
    front, the files written, and how many rows this run added."""

    rows: list[dict[str, Any]]
    best: list[dict[str, Any]]
    front: list[dict[str, Any]]
    columns: list[str]
    files: dict[str, str] = field(default_factory=dict)
    ran: int = 0
    backend: str = ""

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] in ("error", "unstable")]


def run_study(
    spec: StudySpec,
    out: str | Path,
    backend: str = "local",
    address: str | None = None,
    max_evals: int | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    pictures: int = 3,
    create_parents: bool = False,
) -> StudyOutcome:
    """Run (or resume) a study into the folder ``out`` (created if missing; its parent must
    exist unless ``create_parents``). ``progress``: a tqdm bar on stderr (None: when stderr is a terminal).
    ``pictures``: how many best designs to render (0: none)."""
    if max_evals is not None and (
        isinstance(max_evals, bool) or not isinstance(max_evals, int) or max_evals < 1
    ):
        raise InputError("--max-evals", max_evals, "an integer >= 1")
    runner = make_backend(backend, workers=workers, address=address)  # bad options fail before any file
    out = Path(out)
    if create_parents:
        out.parent.mkdir(parents=True, exist_ok=True)
    if not out.parent.resolve().is_dir():
        raise InputError(
            "--out", str(out), f"a folder inside an existing folder ({str(out.parent)!r} is not one)"
        )
    out.mkdir(exist_ok=True)
    columns = columns_for(spec.parameter_names, spec.metrics_needed())
    table = ResultsTable(out / RESULTS, columns)
    done = {r["id"]: r for r in table.read()}
    table.ensure_header()
    total = spec.size(max_evals)
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        initial=min(len(done), total),
        desc=f"study {spec.name}",
        unit="design",
        file=sys.stderr,
        disable=(not sys.stderr.isatty()) if progress is None else not progress,
    )
    ran = 0
    try:
        if spec.sampler == "grid":
            designs = grid_designs(spec.parameters)[:total]
            for i, d in enumerate(designs):
                if i in done and any(done[i].get(k) != v for k, v in d.items()):
                    raise InputError(
                        "--out",
                        str(out),
                        "the folder of this study as it was (its results.csv "
                        f"has design {i} with other values): use another --out",
                    )
            tasks = [(spec, i, d) for i, d in enumerate(designs) if i not in done]
            for row in runner.run(tasks):
                table.append(row)
                done[row["id"]] = row
                ran += 1
                bar.update(1)
        else:
            ran = _optimize(spec, runner, table, done, total, bar)
    finally:
        bar.close()
        runner.close()
    rows = sorted(table.read(), key=lambda r: r["id"])
    outcome = StudyOutcome(
        rows,
        best(rows, spec.objectives, max(pictures, 3)),
        pareto_front(rows, spec.objectives),
        columns,
        {"results": str(out / RESULTS)},
        ran,
        runner.describe(),
    )
    _write_outputs(spec, outcome, out, pictures)
    return outcome


def _optimize(
    spec: StudySpec, runner: Any, table: ResultsTable, done: dict[int, dict], total: int, bar: Any
) -> int:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    samplers = {
        "tpe": optuna.samplers.TPESampler,
        "random": optuna.samplers.RandomSampler,
        "nsga2": optuna.samplers.NSGAIISampler,
    }
    directions = list(spec.objectives.values())
    study = optuna.create_study(directions=directions, sampler=samplers[spec.sampler](seed=spec.seed))
    distributions = {p.name: p.distribution() for p in spec.parameters}
    for i in sorted(done):
        study.add_trial(_frozen(spec, done[i], distributions))
    ran = 0
    while len(study.trials) < total:
        trials = [study.ask() for _ in range(min(spec.batch, total - len(study.trials)))]
        params = {t.number: {p.name: p.suggest(t) for p in spec.parameters} for t in trials}
        rows = {}
        for row in runner.run([(spec, t.number, params[t.number]) for t in trials]):
            table.append(row)
            rows[row["id"]] = row
            ran += 1
            bar.update(1)
        for t in trials:  # told in trial order: the sampler sees the same history on any backend
            row = rows[t.number]
            if row["status"] == "ok" and row["feasible"]:
                study.tell(t, [row[m] for m in spec.objectives])
            else:
                study.tell(t, state=optuna.trial.TrialState.FAIL)
    return ran


def _frozen(spec: StudySpec, row: dict[str, Any], distributions: dict[str, Any]) -> Any:
    import optuna

    params = {k: row[k] for k in distributions}
    if row["status"] == "ok" and row["feasible"]:
        return optuna.trial.create_trial(
            params=params, distributions=distributions, values=[row[m] for m in spec.objectives]
        )
    return optuna.trial.create_trial(
        params=params, distributions=distributions, state=optuna.trial.TrialState.FAIL
    )


def _write_outputs(spec: StudySpec, outcome: StudyOutcome, out: Path, pictures: int) -> None:
    if any(r["feasible"] for r in outcome.rows):
        outcome.files["plot"] = str(
            plot_objectives(out / PLOT, outcome.rows, spec.objectives, spec.parameter_names, spec.name)
        )
    for row in outcome.best[:pictures]:
        name = f"design-{row['id']}.png"
        try:
            render_design(out / name, spec, row)
            outcome.files.setdefault("pictures", [])  # type: ignore[arg-type]
            outcome.files["pictures"].append(str(out / name))  # type: ignore[attr-defined]
        except Exception as e:  # a picture is a courtesy: say why it is missing, keep the study
            print(
                f"magbots study: no picture of design {row['id']}: {type(e).__name__}: {e}", file=sys.stderr
            )
    counts: dict[str, int] = {}
    for r in outcome.rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    summary = {
        "study": spec.name,
        "file": spec.file,
        "scene": spec.scene,
        "evaluate": spec.kind,
        "objectives": spec.objectives,
        "constraints": [c.text for c in spec.constraints],
        "designs": len(outcome.rows),
        "status_counts": counts,
        "best": outcome.best,
        "pareto_front": outcome.front if len(spec.objectives) > 1 else [],
        "backend": outcome.backend,
        "files": outcome.files,
        "written_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    atomic_write_json(out / SUMMARY, json.loads(json.dumps(summary, default=str)))
    outcome.files["summary"] = str(out / SUMMARY)
