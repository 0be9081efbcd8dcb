"""Training configuration: the hyperparameter files and the command-line overrides.

Hyperparameters live in one YAML file per algorithm (``train/hyperparams/ppo.yml``,
``sac.yml``), keyed by env id, in the rl-baselines3-zoo layout. Shared defaults are YAML
anchors merged with ``<<: *name``; top-level keys that start with ``_`` hold anchors only
and are not env ids. The files are read with ``yaml.safe_load`` and no value is ever
``eval``-ed: ``policy_kwargs`` is a mapping whose ``activation_fn`` is a name from
:data:`ACTIVATIONS`, and a learning rate may be a number or ``"lin_<number>"`` (linear decay
to 0, the zoo's spelling, parsed as a float).

An entry's keys:

| key | meaning |
| --- | --- |
| n_timesteps | total env steps (``--timesteps`` overrides) |
| n_envs | parallel envs (``--n-envs`` overrides) |
| vec_env | "auto" (default), "dummy", "subproc" (:func:`choose_vec_env`), "warp" (:mod:`magbots.batch`) |
| normalize | VecNormalize: true, false, or a mapping of its arguments (norm_obs, norm_reward, ...) |
| env_kwargs | keyword arguments of the env (``--env-kwargs k=v`` overrides or adds) |
| policy | the SB3 policy name (MlpPolicy) |
| max_pitch_deg | gait guard: an episode ends once the body pitch leaves +/- this (deg) |
| variants | mapping: variant name -> its changes (below; ``--variant NAME``) |
| policy_kwargs | mapping: net_arch, activation_fn (a name), log_std_init, ortho_init, ... |
| every other key | a keyword argument of the SB3 algorithm (learning_rate, n_steps, ...) |

A variant (``variants.<name>``, chosen with ``--variant NAME``; none: the entry as it is)
holds ``env_kwargs`` merged over the entry's (the command line's ``--env-kwargs`` still win),
``optimizer``: keyword arguments of :func:`magbots.training.baseline_opt.optimize` for the
optimized profile of that variant (e.g. ``max_com_height_mm``; training ignores them), and
any other key, which replaces the entry's. The crawler entries of ppo.yml define the
variant ``crawl`` (the crawl-keeping option of the crawler envs) from one anchor,
``_crawl_keeping``: the single place that names its env kwargs.
"""

from __future__ import annotations

import ast
import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from magbots.errors import InputError

#: The algorithms this module trains, by the name used on the command line.
ALGOS = ("ppo", "sac")

#: The folder of the shipped hyperparameter files (``train/hyperparams`` of the repository).
HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "train" / "hyperparams"

#: Keys of a hyperparameter entry that configure the run, not the SB3 algorithm.
RUN_KEYS = (
    "n_timesteps", "n_envs", "vec_env", "normalize", "env_kwargs", "policy", "max_pitch_deg",
    "variants",
)
#: Keys of a variant that are not hyperparameters (see the module docstring).
VARIANT_KEYS = ("env_kwargs", "optimizer")

#: ``policy_kwargs.activation_fn`` names -> torch.nn class names.
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}

VEC_ENVS = ("auto", "dummy", "subproc", "warp")


def hyperparams_path(algo: str, directory: str | Path | None = None) -> Path:
    if algo not in ALGOS:
        raise InputError("--algo", algo, ", ".join(ALGOS))
    return Path(directory or HYPERPARAMS_DIR) / f"{algo}.yml"


def load_hyperparams_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """All env entries of one hyperparameter file (anchors merged, ``_`` keys dropped)."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file {str(path)!r} does not exist")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise InputError(str(path), type(data).__name__, "a mapping of env id -> hyperparameters")
    out: dict[str, dict[str, Any]] = {}
    for key, entry in data.items():
        if str(key).startswith("_"):
            continue
        if not isinstance(entry, dict):
            raise InputError(f"{path.name}: {key}", entry, "a mapping of hyperparameters")
        out[str(key)] = entry
    return out


def load_hyperparams(
    algo: str, env_id: str, directory: str | Path | None = None
) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` for ``algo`` (a deep copy: callers may mutate it)."""
    path = hyperparams_path(algo, directory)
    entries = load_hyperparams_file(path)
    if env_id not in entries:
        raise InputError(
            f"--env (in {path.name})", env_id, "an env id listed there: " + ", ".join(entries)
        )
    return copy.deepcopy(entries[env_id])


def variant_spec(entry: dict[str, Any], variant: str | None, where: str = "") -> dict[str, Any]:
    """The changes of ``variant`` in one env entry (``{}`` for None), validated: a mapping
    whose ``env_kwargs`` and ``optimizer`` are mappings."""
    if variant is None:
        return {}
    variants = entry.get("variants") or {}
    if not isinstance(variants, dict):
        raise InputError(f"variants{where}", variants, "a mapping of name -> changes")
    if variant not in variants:
        allowed = ", ".join(map(str, variants)) or "none: this entry defines no variants"
        raise InputError(f"--variant{where}", variant, allowed)
    spec = variants[variant]
    if not isinstance(spec, dict):
        raise InputError(f"variants.{variant}{where}", spec, "a mapping")
    for key in VARIANT_KEYS:
        if not isinstance(spec.get(key) or {}, dict):
            raise InputError(f"variants.{variant}.{key}{where}", spec[key], "a mapping")
    return copy.deepcopy(spec)


def load_variant(
    algo: str, env_id: str, variant: str | None, directory: str | Path | None = None
) -> dict[str, Any]:
    """:func:`variant_spec` of ``env_id``'s entry in ``algo``'s file."""
    entry = load_hyperparams(algo, env_id, directory)
    return variant_spec(entry, variant, f" (of {env_id} in {algo}.yml)")


def variant_names(algo: str, env_id: str, directory: str | Path | None = None) -> list[str]:
    """The variants ``env_id``'s entry defines (may be empty)."""
    return list(load_hyperparams(algo, env_id, directory).get("variants") or {})


def parse_value(text: str) -> Any:
    """A command-line value: a Python literal (``ast.literal_eval``: numbers, strings,
    True/False/None, tuples, lists, dicts), else the text itself. Never ``eval``."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def parse_env_kwargs(items: list[str] | None, option: str = "--env-kwargs") -> dict[str, Any]:
    """``["k=v", ...]`` -> ``{k: parse_value(v)}`` (``k`` must be an identifier)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise InputError(option, item, "KEY=VALUE with KEY an identifier")
        out[key] = parse_value(value.strip())
    return out


def learning_rate_schedule(value: Any) -> Any:
    """A number, or ``"lin_<x>"``: linear decay from x to 0 over training (SB3 passes the
    remaining progress, 1 -> 0)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        if math.isfinite(value) and value > 0:
            return float(value)
    elif isinstance(value, str) and value.startswith("lin_"):
        try:
            start = float(value[4:])
        except ValueError:
            start = math.nan
        if math.isfinite(start) and start > 0:
            return _LinearSchedule(start)
    raise InputError("learning_rate", value, 'a number > 0 or "lin_<number>"')


@dataclass(frozen=True)
class _LinearSchedule:
    """Picklable linear schedule (a lambda would not survive model.save/load)."""

    start: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.start


def policy_kwargs_from(mapping: dict[str, Any] | None) -> dict[str, Any]:
    """The YAML ``policy_kwargs`` mapping with ``activation_fn`` resolved to a torch class."""
    if mapping is None:
        return {}
    if not isinstance(mapping, dict):
        raise InputError("policy_kwargs", mapping, "a mapping (net_arch, activation_fn, ...)")
    out = dict(mapping)
    if "activation_fn" in out:
        import torch.nn

        name = out["activation_fn"]
        if name not in ACTIVATIONS:
            raise InputError("policy_kwargs.activation_fn", name, ", ".join(ACTIVATIONS))
        out["activation_fn"] = getattr(torch.nn, ACTIVATIONS[name])
    return out


@dataclass
class TrainConfig:
    """Everything one training run needs; :meth:`to_json` is what run.json records.

    Attributes:
        env_id: a registered id (magbots/Crawler-v0, ...).
        algo: "ppo" or "sac".
        total_timesteps: env steps to train for.
        seed: the seed of the model, the envs and the evaluation.
        n_envs: parallel training envs.
        vec_env: "auto", "dummy" or "subproc".
        normalize: VecNormalize arguments (empty: no normalization).
        env_kwargs: keyword arguments of the env.
        policy: the SB3 policy name.
        algo_kwargs: keyword arguments of the SB3 algorithm, as in the YAML file.
        hyperparams_file: where the entry came from.
        torch_threads: torch.set_num_threads (1: measured fastest on small machines).
        video: render policy.mp4 and baseline.mp4.
        max_pitch_deg: training-time gait guard (None: off).
        eval_cycles: paper cycles in the evaluation window (None: the robot's default,
            :data:`magbots.training.evaluate.EVAL_CYCLES`; smoke tests use fewer).
        variant: the hyperparameter file's variant applied (None: the plain entry).
    """

    env_id: str
    algo: str
    total_timesteps: int
    seed: int = 0
    n_envs: int = 1
    vec_env: str = "auto"
    normalize: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy: str = "MlpPolicy"
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams_file: str | None = None
    torch_threads: int = 1
    video: bool = False
    eval_cycles: int | None = None
    max_pitch_deg: float | None = None
    variant: str | None = None

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise InputError("algo", self.algo, ", ".join(ALGOS))
        for name in ("total_timesteps", "n_envs", "torch_threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(name, v, "an integer >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError("seed", self.seed, "an integer >= 0")
        if self.vec_env not in VEC_ENVS:
            raise InputError("vec_env", self.vec_env, ", ".join(VEC_ENVS))
        ec = self.eval_cycles
        if ec is not None and (isinstance(ec, bool) or not isinstance(ec, int) or ec < 1):
            raise InputError("eval_cycles", ec, "None or an integer >= 1")
        mp = self.max_pitch_deg
        if mp is not None and not (isinstance(mp, int | float) and 0 < mp < math.inf):
            raise InputError("max_pitch_deg", mp, "None or a number of degrees > 0")
        if not isinstance(self.env_kwargs, dict):
            raise InputError("env_kwargs", self.env_kwargs, "a mapping")

    def to_json(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "algo": self.algo,
            "total_timesteps": self.total_timesteps,
            "seed": self.seed,
            "n_envs": self.n_envs,
            "vec_env": self.vec_env,
            "normalize": self.normalize,
            "env_kwargs": self.env_kwargs,
            "policy": self.policy,
            "algo_kwargs": self.algo_kwargs,
            "hyperparams_file": self.hyperparams_file,
            "torch_threads": self.torch_threads,
            "video": self.video,
            "eval_cycles": self.eval_cycles,
            "max_pitch_deg": self.max_pitch_deg,
            "variant": self.variant,
        }

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> TrainConfig:
        return cls(**{k: obj[k] for k in cls.__dataclass_fields__ if k in obj})


def _normalize_arg(value: Any) -> dict[str, Any]:
    if value is None or value is False:
        return {}
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if isinstance(value, dict):
        return dict(value)
    raise InputError("normalize", value, "true, false or a mapping of VecNormalize arguments")


def make_config(
    env_id: str,
    algo: str,
    timesteps: int | None = None,
    seed: int = 0,
    n_envs: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams_dir: str | Path | None = None,
    vec_env: str | None = None,
    torch_threads: int = 1,
    video: bool = False,
    variant: str | None = None,
    hp_overrides: dict[str, Any] | None = None,
    eval_cycles: int | None = None,
) -> TrainConfig:
    """The run's configuration: the file's entry for ``env_id``, changed by ``variant``
    (see the module docstring), then overridden by the arguments that are not None
    (``env_kwargs`` are merged into the file's and the variant's; ``hp_overrides``
    replace entries' keys, e.g. ``{"n_steps": 128}`` for a smoke run)."""
    hp = load_hyperparams(algo, env_id, hyperparams_dir)
    spec = variant_spec(hp, variant, f" (of {env_id} in {algo}.yml)")
    variant_env = spec.pop("env_kwargs", None) or {}
    spec.pop("optimizer", None)
    hp.update(spec)
    hp.update(copy.deepcopy(hp_overrides or {}))
    run = {k: hp.pop(k) for k in RUN_KEYS if k in hp}
    kwargs = dict(run.get("env_kwargs") or {})
    kwargs.update(variant_env)
    kwargs.update(env_kwargs or {})
    total = timesteps if timesteps is not None else run.get("n_timesteps")
    if total is None:
        raise InputError("n_timesteps", None, f"set in the {algo}.yml entry or --timesteps")
    return TrainConfig(
        env_id=env_id,
        algo=algo,
        total_timesteps=int(total),
        seed=seed,
        n_envs=int(n_envs if n_envs is not None else run.get("n_envs", 1)),
        vec_env=vec_env or run.get("vec_env", "auto"),
        normalize=_normalize_arg(run.get("normalize")),
        env_kwargs=kwargs,
        policy=run.get("policy", "MlpPolicy"),
        max_pitch_deg=run.get("max_pitch_deg"),
        algo_kwargs=hp,
        hyperparams_file=str(hyperparams_path(algo, hyperparams_dir)),
        torch_threads=torch_threads,
        video=video,
        eval_cycles=eval_cycles,
        variant=variant,
    )


def algo_kwargs_for_sb3(algo_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The YAML algorithm arguments in the types SB3 takes (schedules, torch classes)."""
    out = dict(algo_kwargs)
    if "learning_rate" in out:
        out["learning_rate"] = learning_rate_schedule(out["learning_rate"])
    if "policy_kwargs" in out:
        out["policy_kwargs"] = policy_kwargs_from(out["policy_kwargs"])
    if "train_freq" in out and isinstance(out["train_freq"], list):
        out["train_freq"] = tuple(out["train_freq"])
    return out
