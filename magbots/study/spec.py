"""The study file (TOML), validated: one-line errors naming the file, the key, the value and
what is allowed (as for scene files).

Schema::

    [study]
    name = "crawler-films"          # optional, default: the file's stem
    scene = "crawler"               # a shipped scene or a .toml path (relative to this file)
    evaluate = "crawl"              # static | crawl | swim (magbots.study.objectives)
    preset = "fast"                 # optional: the scene's own otherwise
    sampler = "grid"                # grid, or an optuna sampler: tpe | random | nsga2
    trials = 24                     # optimizer: designs to evaluate (grid: all, or --max-evals)
    batch = 4                       # optimizer: designs asked per round, told back in order
    seed = 0                        # optimizer's seed
    constraints = ["peak_mT <= 40", "strain_per_cycle >= 0"]
    [fixed]                         # values every design shares (scene keys or arguments)
    cycles = 3
    [parameters]                    # what varies: a list of values, or a range
    "structure.sides" = ["-/+/+", "+/+/+"]
    peak_mT = { low = 20.0, high = 40.0, steps = 3 }    # log = true, integer = true
    [objectives]                    # metric = "maximize" | "minimize"
    strain_per_cycle = "maximize"

A constraint is "NAME OP NUMBER" (OP one of <= >= < > == !=). One on parameters only
(the names in [parameters] or [fixed]) keeps a design from running: its row says
"skipped" and why. One on a metric marks a finished design infeasible (``feasible``
false), so it is neither best nor on the Pareto front. With an optimizer the study is the
same on every backend: each round asks ``batch`` designs of a seeded sampler, evaluates
them wherever, and tells them back in order.
"""

from __future__ import annotations

import math
import operator
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from magbots.errors import SceneError
from magbots.scene import resolve_scene_path
from magbots.study.objectives import DEFAULT_ARGUMENTS, KINDS, evaluation_arguments, metrics_of
from magbots.study.space import Choice, Parameter, Range, grid_size

SCENE_TABLES = ("structure", "arena", "field", "effects", "solver")
SAMPLERS = ("grid", "tpe", "random", "nsga2")
DIRECTIONS = ("maximize", "minimize")
_OPERATORS = {
    "<=": operator.le,
    ">=": operator.ge,
    "<": operator.lt,
    ">": operator.gt,
    "==": operator.eq,
    "!=": operator.ne,
}
_CONSTRAINT = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(<=|>=|==|!=|<|>)\s*([-+0-9.eE]+|inf|-inf)\s*$")


@dataclass(frozen=True)
class Constraint:
    name: str
    op: str
    bound: float
    text: str

    def holds(self, value: Any) -> bool:
        if value is None or isinstance(value, str):
            return False
        value = float(value)
        return math.isfinite(value) and _OPERATORS[self.op](value, self.bound)


@dataclass(frozen=True)
class StudySpec:
    name: str
    file: str
    scene: str  # resolved: a shipped name or an absolute path
    scene_raw: dict[str, Any]  # the scene file's TOML, to which scene keys are applied
    kind: str
    preset: str | None
    sampler: str
    trials: int | None
    batch: int
    seed: int
    parameters: list[Parameter]
    fixed: dict[str, Any]
    objectives: dict[str, str]  # metric -> direction
    constraints: list[Constraint] = field(default_factory=list)

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def design_constraints(self) -> list[Constraint]:
        names = set(self.parameter_names) | set(self.fixed)
        return [c for c in self.constraints if c.name in names]

    def metric_constraints(self) -> list[Constraint]:
        names = set(self.parameter_names) | set(self.fixed)
        return [c for c in self.constraints if c.name not in names]

    def metrics_needed(self) -> list[str]:
        return list(dict.fromkeys([*self.objectives, *(c.name for c in self.metric_constraints())]))

    def size(self, max_evals: int | None = None) -> int:
        n = grid_size(self.parameters) if self.sampler == "grid" else int(self.trials or 0)
        return n if max_evals is None else min(n, max_evals)


def _fail(file: str, key: str, value: object, allowed: str) -> SceneError:
    return SceneError(f"{file}: {key} = {value!r} is invalid; allowed: {allowed}")


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _parameter(file: str, name: str, v: Any) -> Parameter:
    key = f"parameters.{name}"
    if isinstance(v, list):
        if (
            not v
            or not all(isinstance(x, bool | int | float | str) for x in v)
            or len(set(map(repr, v))) != len(v)
        ):
            raise _fail(file, key, v, "a non-empty list of distinct numbers, strings or booleans")
        return Choice(name, tuple(v))
    if isinstance(v, dict):
        extra = set(v) - {"low", "high", "steps", "log", "integer"}
        if extra or not _number(v.get("low")) or not _number(v.get("high")) or not v["low"] <= v["high"]:
            raise _fail(
                file,
                key,
                v,
                "{ low = number, high = number >= low, steps = integer >= 1, log = bool, integer = bool }",
            )
        steps = v.get("steps")
        if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
            raise _fail(file, f"{key}.steps", steps, "an integer >= 1")
        log, integer = v.get("log", False), v.get("integer", False)
        if not isinstance(log, bool) or not isinstance(integer, bool):
            raise _fail(file, key, v, "log and integer as true/false")
        if log and v["low"] <= 0:
            raise _fail(file, f"{key}.low", v["low"], "> 0 with log = true")
        return Range(name, float(v["low"]), float(v["high"]), steps, log, integer)
    raise _fail(file, key, v, "a list of values or a table { low, high, steps }")


def _check_name(file: str, table: str, name: str, kind: str) -> None:
    if name.split(".", 1)[0] in SCENE_TABLES and "." in name:
        return
    allowed = evaluation_arguments(kind)
    if name not in allowed:
        raise _fail(
            file,
            f"{table}.{name}",
            name,
            f"a scene key ({', '.join(t + '.*' for t in SCENE_TABLES)}) or one "
            f"of the {kind} arguments {', '.join(allowed)}",
        )


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study file (see the module docstring)."""
    from magbots.study.evaluate import scene_for

    p = Path(path)
    if not p.is_file():
        raise SceneError(f"study file {str(p)!r} does not exist")
    file = str(p)
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise SceneError(f"{file}: not UTF-8 text; allowed: a UTF-8 TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{file}: malformed TOML: {e}") from None
    extra = set(raw) - {"study", "fixed", "parameters", "objectives"}
    if extra:
        raise _fail(
            file, sorted(extra)[0], raw[sorted(extra)[0]], "the tables study, fixed, parameters, objectives"
        )
    st = raw.get("study", {})
    known = {"name", "scene", "evaluate", "preset", "sampler", "trials", "batch", "seed", "constraints"}
    for k in st:
        if k not in known:
            raise _fail(file, f"study.{k}", st[k], "one of the keys " + ", ".join(sorted(known)))
    scene_arg = st.get("scene")
    if not isinstance(scene_arg, str):
        raise _fail(file, "study.scene", scene_arg, "a scene name or a path to a .toml file")
    if scene_arg.endswith(".toml") and not Path(scene_arg).is_absolute():
        scene_arg = str((p.parent / scene_arg).resolve())
    scene_path = resolve_scene_path(scene_arg)
    with scene_path.open("rb") as f:
        scene_raw = tomllib.load(f)
    scene_raw.setdefault("name", scene_path.stem)
    kind = st.get("evaluate")
    if kind not in KINDS:
        raise _fail(file, "study.evaluate", kind, ", ".join(KINDS))
    preset = st.get("preset")
    if preset is not None:
        from magbots.presets import PRESETS

        if preset not in PRESETS:
            raise _fail(file, "study.preset", preset, ", ".join(PRESETS))
    sampler = st.get("sampler", "grid")
    if sampler not in SAMPLERS:
        raise _fail(file, "study.sampler", sampler, ", ".join(SAMPLERS))
    trials = st.get("trials")
    if sampler != "grid" and (not isinstance(trials, int) or isinstance(trials, bool) or trials < 1):
        raise _fail(file, "study.trials", trials, "an integer >= 1 (an optimizer needs a number of designs)")
    study_name = st.get("name", p.stem)
    if not isinstance(study_name, str) or not re.fullmatch(r"[\w.-]+", study_name):
        raise _fail(
            file,
            "study.name",
            study_name,
            "a name of letters, digits, '.', '-' and '_' (it names the output folder)",
        )
    batch, seed = st.get("batch", 4), st.get("seed", 0)
    for k, v in (("batch", batch), ("seed", seed)):
        if not isinstance(v, int) or isinstance(v, bool) or v < (1 if k == "batch" else 0):
            raise _fail(file, f"study.{k}", v, "an integer >= 1" if k == "batch" else "an integer >= 0")

    params_raw = raw.get("parameters", {})
    if not isinstance(params_raw, dict) or not params_raw:
        raise _fail(file, "parameters", params_raw, "a table with at least one parameter")
    parameters = [_parameter(file, k, v) for k, v in params_raw.items()]
    fixed = raw.get("fixed", {})
    if not isinstance(fixed, dict):
        raise _fail(file, "fixed", fixed, "a table of values")
    for table, names in (("parameters", list(params_raw)), ("fixed", list(fixed))):
        for name in names:
            _check_name(file, table, name, kind)
    both = set(params_raw) & set(fixed)
    if both:
        raise _fail(file, "fixed", sorted(both), "names that are not also in [parameters]")
    if sampler == "grid":
        for prm in parameters:
            if isinstance(prm, Range) and prm.steps is None:
                raise _fail(file, f"parameters.{prm.name}.steps", None, "an integer >= 1 on a grid")

    metrics = metrics_of(kind)
    objectives = raw.get("objectives", {})
    if not isinstance(objectives, dict) or not objectives:
        raise _fail(
            file,
            "objectives",
            objectives,
            f'a table of metric = "maximize"/"minimize"; metrics of {kind}: {", ".join(metrics)}',
        )
    for name, direction in objectives.items():
        if name not in metrics:
            raise _fail(file, f"objectives.{name}", name, f"a metric of {kind}: {', '.join(metrics)}")
        if direction not in DIRECTIONS:
            raise _fail(file, f"objectives.{name}", direction, '"maximize" or "minimize"')

    constraints = []
    texts = st.get("constraints", [])
    if not isinstance(texts, list):
        raise _fail(file, "study.constraints", texts, 'a list of "NAME OP NUMBER" strings')
    for text in texts:
        m = _CONSTRAINT.match(text) if isinstance(text, str) else None
        if not m:
            raise _fail(file, "study.constraints", text, '"NAME OP NUMBER", OP one of <= >= < > == !=')
        name = m.group(1)
        if name not in params_raw and name not in fixed and name not in metrics:
            raise _fail(file, "study.constraints", text, f"a constraint on a parameter or a metric of {kind}")
        try:
            bound = float(m.group(3))
        except ValueError:
            raise _fail(file, "study.constraints", text, "a number on the right") from None
        constraints.append(Constraint(name, m.group(2), bound, text.strip()))

    spec = StudySpec(
        name=study_name,
        file=file,
        scene=scene_arg,
        scene_raw=scene_raw,
        kind=kind,
        preset=preset,
        sampler=sampler,
        trials=trials,
        batch=batch,
        seed=seed,
        parameters=parameters,
        fixed=dict(fixed),
        objectives=dict(objectives),
        constraints=constraints,
    )
    # Every scene key must be one the scene file accepts: check on the first value of each.
    first = {prm.name: (prm.values[0] if isinstance(prm, Choice) else _low(prm)) for prm in parameters}
    try:
        scene_for(spec, first)
    except SceneError as e:
        raise SceneError(f"{file}: a design of this study is not a valid scene: {e}") from None
    return spec


def _low(prm: Range) -> float | int:
    return round(prm.low) if prm.integer else prm.low


def defaults(kind: str) -> dict[str, Any]:
    return dict(DEFAULT_ARGUMENTS[kind])
