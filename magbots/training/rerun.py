"""The training re-run: every reported training result, from a fresh clone, in one command.

    python -m magbots.training.rerun [--target crawler|dual|swimmer ...] [--smoke]
        [--out DIR] [--only GLOB ...] [--dry-run] [--table-only] [--allow-dirty]
        [--no-crawl-variant] [--estimate]
    train/rerun_all.sh [the same options]

Runs, in this order, each step a command of train/ called in this process (the command is
printed, and recorded in the step's own result file, so any step can be re-run alone):

1. the paper profile of each env (``train/paper_baseline.py``): ``<env>-paper.json``;
2. the optimized paper profile family (``train/optimize_baseline.py``), plain and, for the
   crawlers, with the crawl-keeping variant: ``<env>-opt.json``, ``<env>-opt-crawl.json``;
3. PPO (``train/train.py --algo ppo``), plain and crawl-keeping: ``<env>-ppo/``,
   ``<env>-ppo-crawl/``; for the swimmer also the README's 80k-step continuation,
   ``swimmer-ppo-ft/``;
4. the table (:func:`write_table`): ``README.md`` and ``summary.json`` in the same folder.

The envs (:data:`TARGETS`): ``crawler`` (magbots/Crawler-v0), ``dual`` (magbots/DualCrawler-v0
rewarded towards +x, ``dual-fwd``, and towards -x, ``dual-back``: the direction is an env
argument the policy does not observe, so each direction is its own run) and ``swimmer``
(magbots/FrogSwimmer-v0). Hyperparameters, env kwargs and the crawl-keeping variant all come
from train/hyperparams/ppo.yml (its ``_crawl_keeping`` anchor names the variant's env kwargs).

Results go to ``docs/training/rerun-<git revision, 12 hex>/`` (``--out`` to change); every
result file records the full revision and whether the tree was dirty. A dirty tree is
refused (``--allow-dirty`` runs it into ``...-dirty``), and so is a crawl-keeping variant
whose env kwargs are still empty (``--no-crawl-variant`` leaves those steps out).

Resumable: a step whose result is complete (a run folder whose run.json says "done", an
optimizer file no longer "running", a paper file) is skipped, so an interrupted re-run
continues where it stopped; a half-trained PPO run starts again. ``--smoke`` runs every
step a few hundred env steps long on the "fast" preset into ``runs/rerun-smoke-<rev>/``: it
proves the pipeline end to end, its numbers mean nothing. See docs/training-rerun.md.
"""

from __future__ import annotations

import argparse
import fnmatch
import importlib.util
import json
import math
import shlex
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from magbots.io import atomic_write_json, atomic_write_text

REPO = Path(__file__).resolve().parents[2]
TRAIN_DIR = REPO / "train"


@dataclass(frozen=True)
class Target:
    """One env of the re-run: a name (file prefix), the env id, env kwargs of this target
    (beside ppo.yml's), the group ``--target`` selects, and its label in the table."""

    name: str
    env_id: str
    env_kwargs: tuple[tuple[str, Any], ...]
    group: str
    label: str


#: Every env of the re-run, in table order.
TARGETS: tuple[Target, ...] = (
    Target("crawler", "magbots/Crawler-v0", (), "crawler", "Crawler-v0"),
    Target("dual-fwd", "magbots/DualCrawler-v0", (("forward_direction", 1),), "dual",
           "DualCrawler-v0, towards +x"),
    Target("dual-back", "magbots/DualCrawler-v0", (("forward_direction", -1),), "dual",
           "DualCrawler-v0, towards -x"),
    Target("swimmer", "magbots/FrogSwimmer-v0", (), "swimmer", "FrogSwimmer-v0"),
)
GROUPS = ("crawler", "dual", "swimmer")
#: The variant of the crawler entries that keeps the task a crawl (ppo.yml, _crawl_keeping).
CRAWL_VARIANT = "crawl"
#: The swimmer's continuation (train/README.md: 180k steps, then 80k more).
SWIMMER_FT_TIMESTEPS = 80_000

#: --smoke: every env on the cheap preset, a few hundred steps, one-cycle windows.
SMOKE_ENV_KWARGS = {"preset": "fast"}
SMOKE_ARGS = {
    "paper": ["--eval-cycles", "1"],
    "opt": ["--method", "nelder-mead", "--maxfev", "3", "--window-cycles", "1"],
    "ppo": ["--timesteps", "256", "--n-envs", "1", "--vec-env", "dummy", "--eval-cycles", "1",
            "--hp", "n_steps=128", "batch_size=64", "n_epochs=1"],
    "ppo-ft": ["--timesteps", "128", "--n-envs", "1", "--vec-env", "dummy",
               "--eval-cycles", "1"],
}
STAGES = ("paper", "opt", "ppo", "ppo-ft")
SCRIPTS = {"paper": "paper_baseline.py", "opt": "optimize_baseline.py", "ppo": "train.py",
           "ppo-ft": "train.py"}


@dataclass
class Step:
    """One command of the re-run and the file or folder it writes."""

    name: str
    stage: str
    target: Target
    variant: str | None
    argv: list[str]
    output: Path
    parent: str | None = None  # a step that must be done first (the swimmer's continuation)

    @property
    def script(self) -> str:
        return f"train/{SCRIPTS[self.stage]}"

    def command(self) -> str:
        return shlex.join(["python", self.script, *self.argv])

    def done(self) -> bool:
        return step_done(self.stage, self.output)


def step_done(stage: str, output: Path) -> bool:
    """Whether a step's result is complete (see the module docstring)."""
    try:
        if stage in ("ppo", "ppo-ft"):
            return json.loads((output / "run.json").read_text()).get("status") == "done"
        if not output.is_file():
            return False
        data = json.loads(output.read_text())
        return stage == "paper" or data.get("stopped") not in (None, "running")
    except (OSError, ValueError):
        return False


def _kwargs_args(kwargs: dict[str, Any]) -> list[str]:
    """``--env-kwargs k=v ...`` that :func:`~magbots.training.config.parse_env_kwargs` reads
    back as ``kwargs`` (a plain word needs no quotes)."""
    from magbots.training.config import parse_value

    if not kwargs:
        return []
    items = [f"{k}={v}" if isinstance(v, str) and parse_value(v) == v else f"{k}={v!r}"
             for k, v in kwargs.items()]
    return ["--env-kwargs", *items]


def _path_arg(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it (readable, and the
    same commands work in any clone), else absolute."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def variants_of(target: Target, crawl_variant: bool = True) -> list[str | None]:
    """The target's variants: None (plain) and, where its ppo.yml entry defines it, crawl."""
    from magbots.training.config import variant_names

    out: list[str | None] = [None]
    if crawl_variant and CRAWL_VARIANT in variant_names("ppo", target.env_id):
        out.append(CRAWL_VARIANT)
    return out


def plan(
    out_dir: Path, groups: tuple[str, ...] = GROUPS, smoke: bool = False,
    crawl_variant: bool = True,
) -> list[Step]:
    """Every step of the re-run into ``out_dir``, in order (stages, then targets)."""
    targets = [t for t in TARGETS if t.group in groups]
    steps: list[Step] = []
    for stage in STAGES:
        for t in targets:
            kwargs = {**dict(t.env_kwargs), **(SMOKE_ENV_KWARGS if smoke else {})}
            common = ["--env", t.env_id, *_kwargs_args(kwargs)]
            extra = SMOKE_ARGS[stage] if smoke else []
            if stage == "ppo-ft":
                if t.group != "swimmer":
                    continue
                parent = out_dir / f"{t.name}-ppo"
                steps.append(Step(
                    f"{t.name}-ppo-ft", stage, t, None,
                    [*common, "--algo", "ppo", "--init-from", _path_arg(parent),
                     *(extra or ["--timesteps", str(SWIMMER_FT_TIMESTEPS)]),
                     "--out", _path_arg(out_dir / f"{t.name}-ppo-ft")],
                    out_dir / f"{t.name}-ppo-ft", parent=f"{t.name}-ppo"))
                continue
            variants = [None] if stage == "paper" else variants_of(t, crawl_variant)
            for v in variants:
                suffix = "" if v is None else f"-{v}"
                var = [] if v is None else ["--variant", v]
                if stage == "paper":
                    name, output = f"{t.name}-paper", out_dir / f"{t.name}-paper.json"
                    argv = [*common, *var, *extra, "--out", _path_arg(output)]
                elif stage == "opt":
                    name, output = f"{t.name}-opt{suffix}", out_dir / f"{t.name}-opt{suffix}.json"
                    argv = [*common, *var, *extra, "--out", _path_arg(output)]
                else:
                    name, output = f"{t.name}-ppo{suffix}", out_dir / f"{t.name}-ppo{suffix}"
                    argv = [*common, "--algo", "ppo", *var, *extra, "--out", _path_arg(output)]
                steps.append(Step(name, stage, t, v, argv, output))
    return steps


def _script_main(stage: str):
    """The ``main(argv)`` of a train/ script, loaded from its file (train/ is no package)."""
    path = TRAIN_DIR / SCRIPTS[stage]
    spec = importlib.util.spec_from_file_location(f"_magbots_train_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise FileNotFoundError(f"{str(path)!r} is missing")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def default_out_dir(smoke: bool, state: dict[str, Any]) -> Path:
    """``docs/training/rerun-<rev12>`` (smoke: ``runs/rerun-smoke-<rev12>``), ``-dirty``
    appended for a dirty tree, ``norev`` outside a checkout."""
    rev = (state.get("git_revision") or "norev")[:12]
    dirty = "-dirty" if state.get("git_dirty") else ""
    if smoke:
        return REPO / "runs" / f"rerun-smoke-{rev}{dirty}"
    return REPO / "docs" / "training" / f"rerun-{rev}{dirty}"


def placeholder_variant(env_id: str = "magbots/Crawler-v0") -> bool:
    """True while the crawl-keeping variant names no env kwargs (ppo.yml, _crawl_keeping)."""
    from magbots.training.config import load_variant

    return not (load_variant("ppo", env_id, CRAWL_VARIANT).get("env_kwargs") or {})


def run_steps(steps: list[Step], out_dir: Path, log=print) -> list[dict[str, Any]]:
    """Run the steps not done yet, in order; ``steps.json`` in ``out_dir`` records each
    one's command, status, return code, wall time (and error). A failing step does not
    stop the others (a step whose parent is not done is skipped)."""
    from magbots.training.run import git_state

    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = out_dir / "steps.json"
    try:
        records: dict[str, Any] = json.loads(log_path.read_text())
    except (OSError, ValueError):
        records = {}
    done_names = {s.name for s in steps if s.done()}
    out: list[dict[str, Any]] = []
    for i, step in enumerate(steps, 1):
        head = f"[{i}/{len(steps)}] {step.name}"
        if step.name in done_names:
            log(f"{head}: done, skipped ({step.output})")
            out.append({**records.get(step.name, {}), "name": step.name, "skipped": True})
            continue
        if step.parent is not None and step.parent not in done_names:
            log(f"{head}: skipped, its parent {step.parent} is not done")
            rec = {"name": step.name, "command": step.command(), "status": "blocked"}
            out.append(rec)
            continue
        log(f"{head}: {step.command()}")
        rec = {"name": step.name, "command": step.command(), "status": "running",
               "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **git_state()}
        records[step.name] = rec
        atomic_write_json(log_path, records)
        start = time.perf_counter()
        try:
            rc = _script_main(step.stage)(list(step.argv))
            rec["rc"] = rc
            rec["status"] = "done" if rc == 0 and step.done() else "failed"
        except Exception as e:  # one failing step must not lose the others
            rec.update(status="failed", error=f"{type(e).__name__}: {e}",
                       traceback=traceback.format_exc(limit=8))
            log(f"{head}: FAILED: {type(e).__name__}: {e}")
        rec["wall_s"] = time.perf_counter() - start
        records[step.name] = rec
        atomic_write_json(log_path, records)
        if rec["status"] == "done":
            done_names.add(step.name)
        log(f"{head}: {rec['status']} in {rec['wall_s']:.1f} s")
        out.append(rec)
    return out


# -- the wall-time estimate -------------------------------------------------------------------

#: PPO steps timed per env by :func:`estimate` (one update: 4 envs x 512 steps).
ESTIMATE_TIMESTEPS = 2048
#: Evaluations of the default differential evolution: popsize x parameters x (maxiter + 1)
#: + 1 (optimize_baseline.py's defaults: 5, 6, 4; plus the paper profile first).
DE_EVALUATIONS = 5 * 6 * (4 + 1) + 1


def estimate(out_dir: Path, groups: tuple[str, ...] = GROUPS, log=print) -> dict[str, Any]:
    """The full re-run's wall time on this machine, extrapolated: per env, PPO for
    :data:`ESTIMATE_TIMESTEPS` steps with the file's settings (train_wall_s, eval_wall_s of
    its run.json) and one optimizer evaluation (a crawl() / swim() over the window);
    then every step of :func:`plan` scaled from those. Writes ``out_dir/estimate.json``."""
    from magbots.training.config import load_hyperparams, make_config
    from magbots.training.evaluate import baseline_result, make_env, paper_profile_of

    out_dir.mkdir(parents=True, exist_ok=True)
    rates: dict[str, dict[str, float]] = {}
    for group in groups:
        t = next(t for t in TARGETS if t.group == group)
        run_dir = out_dir / f"{t.name}-ppo-{ESTIMATE_TIMESTEPS}"
        argv = ["--env", t.env_id, *_kwargs_args(dict(t.env_kwargs)), "--algo", "ppo",
                "--timesteps", str(ESTIMATE_TIMESTEPS), "--out", _path_arg(run_dir)]
        if not step_done("ppo", run_dir):
            log(f"estimate {group}: python train/train.py {shlex.join(argv)}")
            _script_main("ppo")(argv)
        info = json.loads((run_dir / "run.json").read_text())
        kwargs = {**(load_hyperparams("ppo", t.env_id).get("env_kwargs") or {}),
                  **dict(t.env_kwargs)}
        env = make_env(t.env_id, kwargs, reset_noise_scale=0.0).unwrapped
        paper_profile_of(env)  # the switching field's choice first (cached): not timed
        start = time.perf_counter()
        baseline_result(env)
        rates[group] = {"ppo_s_per_step": info["train_wall_s"] / info["trained_timesteps"],
                        "ppo_eval_s": info["eval_wall_s"],
                        "baseline_run_s": time.perf_counter() - start}
        env.close()
    rows = []
    for step in plan(out_dir, groups):
        r = rates[step.target.group]
        if step.stage == "paper":
            # crawl()/swim(), the env rollout, the gait (and the switching field's 2 runs)
            switching = step.target.group == "dual"
            seconds = (5 if switching else 3) * r["baseline_run_s"]
        elif step.stage == "opt":
            seconds = DE_EVALUATIONS * r["baseline_run_s"]
        else:
            steps_n = (SWIMMER_FT_TIMESTEPS if step.stage == "ppo-ft" else
                       make_config(step.target.env_id, "ppo", variant=step.variant).total_timesteps)
            seconds = steps_n * r["ppo_s_per_step"] + r["ppo_eval_s"]
        rows.append({"step": step.name, "estimated_s": seconds})
    result = {"rates": rates, "steps": rows, "total_s": sum(r["estimated_s"] for r in rows),
              "estimate_timesteps": ESTIMATE_TIMESTEPS, "de_evaluations": DE_EVALUATIONS}
    atomic_write_json(out_dir / "estimate.json", result)
    for r in rows:
        log(f"| {r['step']} | {r['estimated_s'] / 60:.1f} min |")
    log(f"total: {result['total_s'] / 3600:.2f} h")
    return result


# -- the table ------------------------------------------------------------------------------


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _speed_key(target: Target) -> str:
    return "mean_speed_mm_s" if target.group == "swimmer" else "speed_mm_s"


def _fmt(value: Any, spec: str = ".2f") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def _gait(metrics: dict | None, crawler: bool = True, window_s: float | None = None) -> str:
    if not metrics:
        return "-"
    parts = []
    duration = metrics.get("duration_s")
    if window_s is not None and duration is not None and duration < window_s - 1e-6:
        # the episode ended before the window: its speed is over the shorter time
        why = metrics.get("ended") or "terminated"
        parts.append(f"**ended at {duration:.1f} of {window_s:.1f} s ({why})**")
    if metrics.get("pitch_range_deg"):
        lo, hi = metrics["pitch_range_deg"]
        parts.append(f"{lo:.0f}..{hi:.0f} deg")
    if metrics.get("max_com_height_mm") is not None and crawler:
        parts.append(f"COM up to {metrics['max_com_height_mm']:.1f} mm")
    return ", ".join(parts) or "-"


def table_rows(out_dir: Path, groups: tuple[str, ...] = GROUPS) -> list[dict[str, Any]]:
    """One row per env, crawl-keeping setting and policy run, from the result files."""
    rows: list[dict[str, Any]] = []
    for t in (t for t in TARGETS if t.group in groups):
        key = _speed_key(t)
        paper = _read_json(out_dir / f"{t.name}-paper.json")
        runs = [(None, f"{t.name}-opt", f"{t.name}-ppo")]
        if (out_dir / f"{t.name}-opt-{CRAWL_VARIANT}.json").exists() or (
                out_dir / f"{t.name}-ppo-{CRAWL_VARIANT}").exists():
            runs.append((CRAWL_VARIANT, f"{t.name}-opt-{CRAWL_VARIANT}",
                         f"{t.name}-ppo-{CRAWL_VARIANT}"))
        if t.group == "swimmer":
            runs.append((None, f"{t.name}-opt", f"{t.name}-ppo-ft"))
        for variant, opt_name, ppo_name in runs:
            opt = _read_json(out_dir / f"{opt_name}.json")
            run = _read_json(out_dir / ppo_name / "run.json")
            ev = _read_json(out_dir / ppo_name / "eval.json")
            wall = (run or {}).get("train_wall_s")
            if run and run.get("init_from"):
                parent = run["init_from"]["run"].get("train_wall_s")
                wall = None if wall is None or parent is None else parent + wall
            rows.append({
                "env": t.label,
                "target": t.name,
                "run": ppo_name,
                "crawl_keeping": variant == CRAWL_VARIANT,
                "metric": key,
                "paper_mm_s": (paper or {}).get("baseline", {}).get(key),
                "paper_gait": (paper or {}).get("gait"),
                "optimized_mm_s": ((opt or {}).get("best") or {}).get(key),
                "optimized_params": ((opt or {}).get("best") or {}).get("params"),
                "optimized_gait": {k: ((opt or {}).get("best") or {}).get(k)
                                   for k in ("pitch_range_deg", "max_com_height_mm")},
                "optimizer_evaluations": (opt or {}).get("evaluations"),
                "optimizer_wall_s": (opt or {}).get("wall_s"),
                "policy_mm_s": ((ev or {}).get("policy") or {}).get(key),
                "policy_gait": (ev or {}).get("policy"),
                "window_s": ((ev or {}).get("measurement") or {}).get("window_s"),
                "policy_timesteps": (run or {}).get("trained_timesteps"),
                "policy_train_wall_s": wall,
                "git": sorted({(d or {}).get("git_revision") or "?"
                               for d in (paper, opt, run) if d is not None}),
                "dirty": any((d or {}).get("git_dirty") for d in (paper, opt, run)),
            })
    return rows


def table_markdown(rows: list[dict[str, Any]], title: str = "Training re-run") -> str:
    """The docs/training-style table of :func:`table_rows`."""
    revs = sorted({r for row in rows for r in row["git"] if r != "?"})
    dirty = any(row["dirty"] for row in rows)
    lines = [
        f"# {title}",
        "",
        f"git revision: {', '.join(revs) or 'unknown'}"
        + (" (DIRTY tree: not reproducible from the commit)" if dirty else "")
        + ("  (MIXED revisions)" if len(revs) > 1 else ""),
        "",
        "Speeds in mm/s along the rewarded direction (crawlers: centre of mass, swimmer: "
        "upward), deterministic policy from rest over the paper's window; the paper profile "
        "and the optimized profile measured by crawl() / swim() on the same env. "
        "`crawl-keeping`: the ppo.yml variant `crawl` (the env's flight option; for the "
        "optimized profile its max_com_height_mm check). A policy whose episode ended "
        "before the window (flight, pitch guard) says so in its gait; its speed is over "
        "the time it ran.",
        "",
        "| env | crawl-keeping | paper profile | optimized profile | policy (PPO) | "
        "policy gait | optimizer: evals, wall | PPO: steps, train wall |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        opt_cost = (f"{r['optimizer_evaluations']}, {_fmt(r['optimizer_wall_s'], '.0f')} s"
                    if r["optimizer_evaluations"] is not None else "-")
        ppo_cost = (f"{r['policy_timesteps']}, {_fmt(r['policy_train_wall_s'], '.0f')} s"
                    if r["policy_timesteps"] is not None else "-")
        run = "" if r["run"].endswith(("-ppo", f"-ppo-{CRAWL_VARIANT}")) else f" ({r['run']})"
        gait = _gait(r["policy_gait"], crawler=r["metric"] == "speed_mm_s", window_s=r.get("window_s"))
        lines.append(
            f"| {r['env']}{run} | {'on' if r['crawl_keeping'] else 'off'} | "
            f"{_fmt(r['paper_mm_s'])} | {_fmt(r['optimized_mm_s'])} | "
            f"{_fmt(r['policy_mm_s'])} | {gait} | {opt_cost} | {ppo_cost} |"
        )
    return "\n".join(lines) + "\n"


def write_table(out_dir: Path, groups: tuple[str, ...] = GROUPS, title: str | None = None) -> str:
    """Write ``README.md`` (the table) and ``summary.json`` (its rows) into ``out_dir``."""
    rows = table_rows(out_dir, groups)
    text = table_markdown(rows, title or f"Training re-run ({out_dir.name})")
    atomic_write_text(out_dir / "README.md", text)
    atomic_write_json(out_dir / "summary.json", {"rows": rows})
    return text


# -- command line ---------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m magbots.training.rerun",
                                description=__doc__.splitlines()[0])
    p.add_argument("--target", action="append", choices=GROUPS, default=None,
                   help="envs to run (repeatable; default all): crawler, dual (both "
                        "directions), swimmer")
    p.add_argument("--smoke", action="store_true",
                   help="a few hundred steps each, fast preset, into runs/rerun-smoke-<rev>")
    p.add_argument("--out", default=None, help="results folder (default: see the docstring)")
    p.add_argument("--only", action="append", default=None, metavar="GLOB",
                   help="only steps whose name matches (e.g. 'dual-*-opt*')")
    p.add_argument("--dry-run", action="store_true", help="print the steps and stop")
    p.add_argument("--table-only", action="store_true", help="only rewrite the table")
    p.add_argument("--allow-dirty", action="store_true",
                   help="run from a dirty tree (results go to ...-dirty)")
    p.add_argument("--no-crawl-variant", action="store_true",
                   help="leave the crawl-keeping variant's steps out")
    p.add_argument("--estimate", action="store_true",
                   help=f"time {ESTIMATE_TIMESTEPS} PPO steps and one baseline run per env "
                        "and extrapolate every step's wall time (into OUT/estimate)")
    args = p.parse_args(argv)

    from magbots.training.run import git_state

    state = git_state()
    groups = tuple(args.target or GROUPS)
    out_dir = Path(args.out) if args.out else default_out_dir(args.smoke, state)
    steps = plan(out_dir, groups, smoke=args.smoke, crawl_variant=not args.no_crawl_variant)
    if args.only:
        steps = [s for s in steps if any(fnmatch.fnmatch(s.name, g) for g in args.only)]
    print(f"git revision {state['git_revision']} (dirty: {state['git_dirty']}); "
          f"results in {out_dir}")
    if args.estimate:
        estimate(out_dir / "estimate", groups)
        return 0
    if args.dry_run:
        for s in steps:
            print(f"{s.name}{' (done)' if s.done() else ''}: {s.command()}")
        return 0
    failed: list[str] = []
    if not args.table_only:
        if state["git_dirty"] and not (args.smoke or args.allow_dirty):
            print("rerun: error: the source tree is dirty (git status), so the results would "
                  "not belong to the commit they name; commit first, or --allow-dirty",
                  file=sys.stderr)
            return 2
        crawl_steps = [s for s in steps if s.variant == CRAWL_VARIANT]
        if crawl_steps and not args.smoke and placeholder_variant():
            print("rerun: error: the crawl-keeping variant names no env kwargs yet: fill "
                  "`_crawl_keeping.env_kwargs` in train/hyperparams/ppo.yml (see "
                  "docs/training-rerun.md), or --no-crawl-variant", file=sys.stderr)
            return 2
        start = time.perf_counter()
        records = run_steps(steps, out_dir)
        failed = [r["name"] for r in records if r.get("status") in ("failed", "blocked")]
        print(f"rerun: {len(records)} steps in {time.perf_counter() - start:.0f} s"
              + (f"; FAILED: {', '.join(failed)}" if failed else ""))
    out_dir.mkdir(parents=True, exist_ok=True)
    print(write_table(out_dir, groups))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
