"""Mutation check: does the test suite catch the physics going wrong? (issue 14)

Two parts, one command (``python -m magbots.bench.mutation``, see docs/mutation.md):

- **physical mutations** (:data:`MUTATIONS`): named, physically meaningful changes (the
  reward's sign, a material number, an effect's coefficient, the warm start, the magnetic
  stabilizer...). Each is a small regex patch of one source or asset file, applied in a
  temporary copy of the repository; a chosen set of tests then runs in that copy and the
  tests that fail are recorded. A mutation no test catches is a hole in the suite. The
  unmutated copy runs the same tests first (the baseline): a test that fails there cannot
  catch anything and is reported.
- **code mutations** with mutmut 3 (``--mutmut``): the generic operator mutations of the
  pure physics modules (``[tool.mutmut]`` in pyproject.toml), in a temporary copy too.

Results go to a Markdown table between markers in docs/mutation.md (written atomically)
and, with ``--json``, to a JSON record. Nothing here is imported by the envs or the physics;
only the standard library and :mod:`magbots.io` are used, so it runs from a fresh clone.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DOC = Path("docs") / "mutation.md"
#: Every mutation run is cut off after this long (s); a cut-off run counts as caught
#: ("timeout": a mutation that makes the code hang is broken code too), and says so.
DEFAULT_TIMEOUT_S = 900.0

_NUMBER = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"


@dataclass(frozen=True)
class Mutation:
    """One named physical mutation.

    Attributes:
        name: short id (the table's first column).
        path: the file it patches, relative to the repository root.
        pattern: a regular expression that must match exactly once in that file (a patch
            that no longer applies is reported as "stale", never silently skipped).
        replacement: ``re.sub`` template for the match; or None with ``scale`` set.
        scale: multiply the number captured by the pattern's first group by this factor.
        tests: pytest node ids (or files) that should catch it.
        what: one line saying what the mutation does, for the table.
    """

    name: str
    path: str
    pattern: str
    tests: tuple[str, ...]
    what: str
    replacement: str | None = None
    scale: float | None = None

    def apply(self, root: Path) -> None:
        """Patch the file under ``root``; raises ValueError if the pattern does not match
        exactly once or the patch changes nothing."""
        target = root / self.path
        text = target.read_text()
        matches = list(re.finditer(self.pattern, text, flags=re.MULTILINE | re.DOTALL))
        if len(matches) != 1:
            raise ValueError(f"{self.path}: pattern {self.pattern!r} matches {len(matches)} times, not once")
        match = matches[0]
        if self.scale is not None:
            number = match.group(1)
            new = repr(float(number) * self.scale)
            replaced = text[: match.start(1)] + new + text[match.end(1):]
        else:
            assert self.replacement is not None
            replaced = text[: match.start()] + match.expand(self.replacement) + text[match.end():]
        if replaced == text and self.name != NO_OP:
            raise ValueError(f"{self.path}: the patch changes nothing")
        target.write_text(replaced)


NO_OP = "no-op (control)"

# The tests each mutation is checked against: the ones that should catch it, named in the
# table. Keep each selection small (the whole check runs in minutes on 2 cores).
_CANTILEVER = "tests/test_cantilever.py::test_small_deflection_matches_euler_bernoulli_at_accurate"
_MATERIALS = "tests/test_cantilever.py::test_the_model_holds_the_materials_literal_numbers"
_JOINT_LAWS = "tests/test_cantilever.py::test_joint_stiffness_laws_from_literal_numbers"
_FLUID = "tests/test_fluid.py"
_CALIBRATION = "tests/test_statics.py::test_eight_cell_calibration_reproduces_the_paper_within_its_residuals"
_CRAWL = "tests/test_crawl.py::test_crawler_moves_forward_near_the_paper_reference"
_INCLINE = "tests/test_substrate_friction.py::test_chain_sticks_below_and_slides_above_the_friction_angle"
_SWIM = "tests/test_swim.py::test_swimmer_beats_control_as_in_the_paper"
_SINK = "tests/test_swim.py::test_idle_swimmer_sinks_at_its_terminal_speed"
_REWARD = "tests/test_envs.py::test_progress_reward_is_the_body_speed_under_the_paper_profile"
_ENV_BANG = "tests/test_stress.py::test_env_bang_bang_at_the_highest_switching_frequency"
_BANG = "tests/test_stress.py::test_bang_bang_at_the_coil_limit_every_physics_step_on_the_substrate"
_WARM = "tests/test_statics.py::test_sweep_warm_starts_from_the_previous_equilibrium"
_TORQUE = "tests/test_cantilever.py::test_torque_is_m_cross_b_at_arbitrary_orientations"
_DERIVATION = "tests/test_joint_derivation.py"
_DERIVED_FOLD = f"{_DERIVATION}::test_a_fold_stiffness_is_the_fe_energy_equivalent_spring_at_100_deg"
_DERIVED_STOP = f"{_DERIVATION}::test_s_outside_stop_and_its_stiffness_are_the_fe_line_past_the_slip"
_MAT = "magbots/assets/materials.toml"
_JOINTS = "magbots/assets/joints.toml"
_JOINTS_FITTED = "magbots/assets/joints-fitted.toml"


def _material(section: str, key: str) -> str:
    """A pattern capturing ``key``'s number inside ``[section]`` of a TOML file."""
    return rf"^\[{re.escape(section)}\][^\[]*?^{key}\s*=\s*{_NUMBER}"


MUTATIONS: tuple[Mutation, ...] = (
    # --- the table ---------------------------------------------------------------
    Mutation("reward sign flipped", "magbots/gym/base.py",
             r'"progress": self\.progress_reward_weight \* speed_bl_s',
             (_REWARD,), "the env's progress reward rewards moving backwards",
             replacement=r'"progress": -self.progress_reward_weight * speed_bl_s'),
    Mutation("added mass x1.1", "magbots/physics/fluid.py", rf"^ADDED_MASS_FRACTION = {_NUMBER}",
             (_FLUID,), "the swimmer's potential-flow added mass", scale=1.1),
    Mutation("sweep warm start removed", "magbots/statics.py",
             r"^(\s*)for (\w+) in fields_T:\n(\s*)",
             (_WARM,), "each sweep point starts from the rest state",
             replacement=r"\1for \2 in fields_T:\n\3self.reset()\n\3"),
    Mutation("E = 3.3 G", "magbots/materials.py", rf"return {_NUMBER} \* self\.shear_modulus_Pa",
             (_CANTILEVER,), "Young's modulus from the shear modulus (3 G: incompressible)", scale=1.1),
    Mutation("block stiffness x3", "magbots/physics/joint_model.py",
             r"return (min\(cell_bending_stiffness\(c, film\) / c\.thickness_m)",
             (_JOINT_LAWS,), "the stop beyond a joint's free range (EI / T_c)",
             replacement=r"return 3.0 * \1"),
    Mutation("A fold stiffness x1.1", _JOINTS, _material("asymmetric", "fold_stiffness_Nm_per_rad"),
             (_DERIVED_FOLD,), "the FE-derived A-joint fold stiffness (assets/joints.toml, the default)",
             scale=1.1),
    Mutation("fitted A fold stiffness x1.1", _JOINTS_FITTED,
             _material("asymmetric", "fold_stiffness_Nm_per_rad"),
             (_CALIBRATION,), "the fitted A-joint fold stiffness (assets/joints-fitted.toml)", scale=1.1),
    Mutation("substrate friction x0.6", "magbots/physics/substrate.py",
             r"return arena\.substrate_friction$", (_CRAWL, _INCLINE), "Coulomb friction of the floor",
             replacement=r"return 0.6 * arena.substrate_friction"),
    Mutation("fluid blunt drag x1.25", "magbots/physics/fluid.py", rf"^DEFAULT_BLUNT_DRAG = {_NUMBER}",
             (_FLUID, _SINK), "the plate's form drag (C_d = 1.2, Hoerner)", scale=1.25),
    Mutation("magnetic stabilizer never engaged", "magbots/physics/model.py",
             r"np\.where\(\s*(magnitude|field_magnitude_T) > self\.stabilizer_onset_T, \1, 0\.0\)",
             (_BANG, _ENV_BANG), "the stabilizer's dampers get ctrl 0 (model counts unchanged)",
             replacement=r"0.0 * \1"),
    Mutation("magnetic stabilizer not built", "magbots/physics/builder.py",
             r"if preset\.magnetic_damping > 0\.0 else \[\]", (_BANG, _ENV_BANG),
             "no stabilizer dampers in the model", replacement="if False else []"),
    # --- every material number -----------------------------------------------------------
    *(
        Mutation(f"{section} {short} x{factor:g}", _MAT, _material(section, key),
                 tests, f"assets/materials.toml [{section}] {key}", scale=factor)
        for section, key, short, factor, tests in (
            ("magnetic-pdms-20", "shear_modulus_Pa", "G", 1.1, (_CANTILEVER, _MATERIALS)),
            ("magnetic-pdms-20", "magnetization_A_per_m", "M", 1.1, (_CANTILEVER, _MATERIALS)),
            ("magnetic-pdms-20", "density_kg_per_m3", "density", 1.1, (_MATERIALS,)),
            ("ecoflex-00-30", "shear_modulus_Pa", "G", 1.1, (_JOINT_LAWS, _MATERIALS)),
            ("ecoflex-00-30", "density_kg_per_m3", "density", 1.1, (_MATERIALS,)),
            ("pdms-15", "shear_modulus_Pa", "G", 1.1, (_MATERIALS,)),
            ("pdms-15", "density_kg_per_m3", "density", 1.1, (_FLUID, _MATERIALS)),
            ("magnetic-pdms-15-3", "shear_modulus_Pa", "G", 1.1, (_MATERIALS,)),
            ("magnetic-pdms-15-3", "magnetization_A_per_m", "M", 1.1, (_MATERIALS,)),
            ("magnetic-pdms-15-3", "density_kg_per_m3", "density", 1.1, (_FLUID, _MATERIALS)),
        )
    ),
    # --- every joint number --------------------------------------------------------------
    Mutation("S gap x1.1", _JOINTS, _material("symmetric", "gap_m"), (_JOINT_LAWS,),
             "assets/joints.toml [symmetric] gap_m", scale=1.1),
    # (test_joint_stiffness_laws reads these two from the file, so it follows them: only the
    # derivation catches them)
    Mutation("S outside stop x1.1", _JOINTS, _material("symmetric", "outside_stop_deg"),
             (_DERIVED_STOP,), "assets/joints.toml [symmetric] outside_stop_deg (FE-derived)",
             scale=1.1),
    Mutation("S outside stop stiffness x1.1", _JOINTS, _material("symmetric", "block_stiffness_Nm_per_rad"),
             (_DERIVED_STOP,),
             "assets/joints.toml [symmetric] block_stiffness_Nm_per_rad (FE-derived)",
             scale=1.1),
    Mutation("S film-bending law x1.1", "magbots/physics/joint_model.py",
             r"return (e_f \* width_m \* film\.thickness_m\*\*3 / \(12\.0 \* span_m\))",
             (_JOINT_LAWS,), "k = E_f W T_f^3 / (12 g) of the S joint", replacement=r"return 1.1 * \1"),
    Mutation("A free range halved", "magbots/physics/joint_model.py",
             r"easy = \(0\.0, math\.pi\)", (_JOINT_LAWS,), "an A joint folds freely to pi",
             replacement="easy = (0.0, math.pi / 2)"),
    # --- each effect's coefficient -------------------------------------------------------
    Mutation("gravity x1.1", "magbots/physics/gravity.py", rf"^STANDARD_GRAVITY_M_S2 = {_NUMBER}",
             (_FLUID,), "standard gravity", scale=1.1),
    Mutation("buoyancy off", "magbots/physics/buoyancy.py",
             r"ratio = \(\(displaced if buoyant else 0\.0\) \+ added\)", (_FLUID, _SINK),
             "Archimedes' force dropped (added mass still weightless)",
             replacement="ratio = (added)"),
    Mutation("skin friction x1.5", "magbots/physics/fluid.py", rf"min\(1\.0, {_NUMBER} / math\.sqrt\(re\)\)",
             (_FLUID,), "Blasius' 1.328 / sqrt(Re)", scale=1.5),
    Mutation("angular drag x2", "magbots/physics/fluid.py", rf"^ANGULAR_DRAG = {_NUMBER}",
             (_FLUID,), "MuJoCo's ellipsoid angular drag coefficient", scale=2.0),
    Mutation("Kutta lift x2", "magbots/physics/fluid.py", rf"^KUTTA_LIFT = {_NUMBER}",
             (_FLUID,), "MuJoCo's ellipsoid Kutta lift coefficient", scale=2.0),
    Mutation("water density x1.1", "magbots/envs/frog-swimmer.toml",
             rf"^fluid_density_kg_per_m3 = {_NUMBER}", (_FLUID, _SINK),
             "the swimmer's water (1000 kg/m3)", scale=1.1),
    Mutation("magnetic torque sign flipped", "magbots/physics/magnetic.py",
             r"gear\[:3\] = sign \* charge", (_CANTILEVER, _TORQUE), "tau = B x m instead of m x B",
             replacement="gear[:3] = -sign * charge"),
    Mutation("magnetic couple x1.1", "magbots/physics/magnetic.py", r"charge = magnitude / lever",
             (_CANTILEVER, _TORQUE), "the couple's charges, |m| / l",
             replacement="charge = 1.1 * magnitude / lever"),
    Mutation("m x B reference flipped", "magbots/physics/magnetic.py",
             r"return np\.cross\(moment_Am2, field_T\)", (_TORQUE,),
             "magnetic.torque(), the m x B helper", replacement="return np.cross(field_T, moment_Am2)"),
    # --- the control -----------------------------------------------------------------------
    Mutation(NO_OP, "magbots/physics/fluid.py", r"^(KUTTA_LIFT = [^\n]*)$", (_FLUID,),
             "a comment added: nothing changes, nothing may fail", replacement=r"\1  # no-op"),
)


@dataclass
class Outcome:
    """What one mutation run found."""

    mutation: Mutation
    status: str  # caught | NOT CAUGHT | stale patch | timeout | error
    caught_by: list[str] = field(default_factory=list)
    ran: int = 0
    wall_s: float = 0.0
    note: str = ""

    def as_dict(self) -> dict:
        m = self.mutation
        return {"mutation": m.name, "file": m.path, "what": m.what, "tests": list(m.tests),
                "status": self.status, "caught_by": self.caught_by, "ran": self.ran,
                "wall_s": round(self.wall_s, 1), "note": self.note}


def _source_files(root: Path) -> list[str]:
    """Files of a work tree: git's tracked and untracked-not-ignored files, else a walk."""
    try:
        out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root,
                             capture_output=True, check=True)
        return [p for p in out.stdout.decode().split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", "__pycache__", ".hypothesis", ".pytest_cache", "mutants", ".ruff_cache", ".venv",
                "venv", "build", "dist", "out", "runs"}  # .gitignore's folders
        files = []
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = [d for d in dirnames if d not in skip]
            files += [str(Path(dirpath, f).relative_to(root)) for f in filenames]
        return files


def copy_repo(src: Path, dst: Path) -> Path:
    """Copy the work tree ``src`` (its source files, symlinks kept) to ``dst``."""
    for rel in _source_files(src):
        s, d = src / rel, dst / rel
        if not s.exists() and not s.is_symlink():
            continue  # deleted in the work tree, not yet in the index
        d.parent.mkdir(parents=True, exist_ok=True)
        if s.is_symlink():
            os.symlink(os.readlink(s), d)
        elif s.is_file():
            shutil.copy2(s, d)
    return dst


def _env(root: Path) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(root), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "OMP_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("PYTEST_ADDOPTS", None)
    return env


def _node_id(case: ET.Element) -> str:
    cls, name = case.get("classname", ""), case.get("name", "")
    parts = cls.split(".")
    # "tests.test_envs" (+ ".TestClass"): the module is the part that starts with test_
    for i in range(len(parts), 0, -1):
        if parts[i - 1].startswith("test_"):
            path = "/".join(parts[:i]) + ".py"
            return "::".join([path, *parts[i:], name])
    return f"{cls}::{name}"


def run_tests(root: Path, tests: Sequence[str], timeout_s: float) -> tuple[list[str], list[str], str]:
    """Run pytest on ``tests`` in ``root``; returns (passed or skipped ids, failed ids, note)."""
    report = root / ".mutation-report.xml"
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
           f"--junitxml={report}", *tests]
    try:
        proc = subprocess.run(cmd, cwd=root, env=_env(root), capture_output=True, text=True,
                              timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return [], [], "timeout"
    if not report.exists():
        tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
        return [], [], "error: " + " / ".join(tail)
    passed, failed = [], []
    for case in ET.parse(report).getroot().iter("testcase"):
        bad = case.find("failure") is not None or case.find("error") is not None
        (failed if bad else passed).append(_node_id(case))
    note = "" if proc.returncode in (0, 1) else f"pytest exit {proc.returncode}: " + " / ".join(
        (proc.stdout + proc.stderr).strip().splitlines()[-2:])
    return passed, failed, note


def run_mutation(mutation: Mutation, src: Path, timeout_s: float, tests: Sequence[str] | None = None,
                 tests_from: Path | None = None, broken: frozenset[str] = frozenset()) -> Outcome:
    """Copy ``src``, apply the mutation, run its tests (or ``tests``), record what failed.
    ``tests_from``: a folder whose tests/ replaces the copy's (the "before" table)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="magbots-mutation-") as tmp:
        root = copy_repo(src, Path(tmp) / "repo")
        if tests_from is not None:
            shutil.rmtree(root / "tests", ignore_errors=True)
            shutil.copytree(tests_from / "tests", root / "tests")
        try:
            mutation.apply(root)
        except (ValueError, OSError) as err:
            return Outcome(mutation, "stale patch", note=str(err), wall_s=time.perf_counter() - t0)
        selected = list(tests if tests is not None else mutation.tests)
        passed, failed, note = run_tests(root, selected, timeout_s)
    caught = sorted(t for t in failed if t not in broken)
    if note == "timeout":
        status = "timeout"
    elif note.startswith("error") and not failed:
        status = "error"
    else:
        status = "caught" if caught else "NOT CAUGHT"
    if mutation.name == NO_OP:
        status = "control ok" if status == "NOT CAUGHT" else f"CONTROL FAILED ({status})"
    return Outcome(mutation, status, caught, len(passed) + len(failed), time.perf_counter() - t0, note)


def baseline_failures(src: Path, tests: Sequence[str], timeout_s: float,
                      tests_from: Path | None = None) -> list[str]:
    """The selected tests that already fail without any mutation."""
    with tempfile.TemporaryDirectory(prefix="magbots-mutation-") as tmp:
        root = copy_repo(src, Path(tmp) / "repo")
        if tests_from is not None:
            shutil.rmtree(root / "tests", ignore_errors=True)
            shutil.copytree(tests_from / "tests", root / "tests")
        _, failed, note = run_tests(root, tests, timeout_s)
    if note:
        raise RuntimeError(f"the unmutated baseline did not run cleanly: {note}")
    return failed


def _short(test: str) -> str:
    """tests/test_fluid.py::test_x[p] -> test_fluid::test_x[p]"""
    return test.removeprefix("tests/").replace(".py::", "::")


def table(outcomes: Sequence[Outcome], title: str) -> str:
    lines = [title, "", "| mutation | what it changes | caught by | status |", "| --- | --- | --- | --- |"]
    for o in outcomes:
        caught = "<br>".join(_short(t) for t in o.caught_by) or "nothing"
        status = o.status + (f" ({o.note})" if o.note and o.status != "caught" else "")
        lines.append(f"| {o.mutation.name} | {o.mutation.what} | {caught} | {status} |")
    caught = sum(o.status in ("caught", "timeout") for o in outcomes)
    real = sum(o.mutation.name != NO_OP for o in outcomes)
    lines += ["", f"{caught} of {real} mutations caught."]
    return "\n".join(lines)


def _caught_line(rows: Sequence[str]) -> str:
    """The count line of a table's rows (their last cell is the status)."""
    names = [r.split(" | ", 1)[0].removeprefix("| ") for r in rows]
    status = [r.rstrip(" |").rsplit(" | ", 1)[-1] for r in rows]
    caught = sum(s.startswith(("caught", "timeout")) for s in status)
    real = sum(n != NO_OP for n in names)
    return f"{caught} of {real} mutations caught."


def merge_rows(body: str, outcomes: Sequence[Outcome], note: str) -> str:
    """A section body written by :func:`table`, with the rows of ``outcomes`` in place of the
    rows of the same mutations (rows in the order of MUTATIONS), the count recomputed
    for the whole table and ``note`` (what was re-run, how long) added under it (earlier
    notes stay)."""
    new = {o.mutation.name: table([o], "").splitlines()[4] for o in outcomes}
    lines = body.rstrip().splitlines()
    rows = [i for i, line in enumerate(lines)
            if line.startswith("| ") and not line.startswith(("| mutation |", "| --- |"))]
    if not rows:
        raise ValueError("the section holds no mutation table to update")
    first, last = rows[0], rows[-1]
    kept = []
    for line in lines[first: last + 1]:
        name = line.split(" | ", 1)[0].removeprefix("| ")
        kept.append(new.pop(name, line))
    kept += [new[o.mutation.name] for o in outcomes if o.mutation.name in new]
    order = {m.name: i for i, m in enumerate(MUTATIONS)}
    kept.sort(key=lambda r: order.get(r.split(" | ", 1)[0].removeprefix("| "), len(order)))
    tail = [line for line in lines[last + 1:] if line.strip() and not line.endswith("mutations caught.")]
    return "\n\n".join(["\n".join([*lines[:first], *kept]), _caught_line(kept), *tail, note])


def read_section(doc: Path, name: str) -> str | None:
    """The text between a section's markers in ``doc`` (see write_section), or None."""
    start, end = f"<!-- mutation:{name} -->", f"<!-- /mutation:{name} -->"
    text = doc.read_text() if doc.exists() else ""
    if start not in text or end not in text:
        return None
    return text.split(start, 1)[1].split(end, 1)[0].strip("\n")


def write_section(doc: Path, name: str, body: str) -> None:
    """Replace the text between ``<!-- mutation:NAME -->`` and ``<!-- /mutation:NAME -->`` in
    ``doc`` (appended if absent), atomically."""
    from magbots.io import atomic_write_text

    start, end = f"<!-- mutation:{name} -->", f"<!-- /mutation:{name} -->"
    text = doc.read_text() if doc.exists() else "# Mutation check\n"
    block = f"{start}\n{body.rstrip()}\n{end}"
    if start in text and end in text:
        before, rest = text.split(start, 1)
        text = before + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    atomic_write_text(doc, text)


def run_physical(src: Path, mutations: Sequence[Mutation], jobs: int, timeout_s: float,
                 full_suite: bool = False, tests_from: Path | None = None,
                 log: Callable[[str], None] = print, whole_files: bool = False) -> list[Outcome]:
    """Run every mutation (``jobs`` at a time); ``full_suite`` runs all tests of the copy
    (the slow, complete version) instead of each mutation's own selection, ``whole_files``
    every test of the files its selection points into (for older tests without those names)."""
    if full_suite:
        selection_of = {m.name: ["tests"] for m in mutations}
    elif whole_files or tests_from is not None:
        selection_of = {m.name: sorted({t.split("::")[0] for t in m.tests}) for m in mutations}
    else:
        selection_of = {m.name: list(m.tests) for m in mutations}
    union = sorted({t for sel in selection_of.values() for t in sel})
    log(f"baseline: {len(union)} selections, unmutated")
    broken = frozenset(baseline_failures(src, union, timeout_s, tests_from))
    if broken:
        log(f"baseline failures (never counted as catching): {sorted(broken)}")

    def one(m: Mutation) -> Outcome:
        o = run_mutation(m, src, timeout_s, selection_of[m.name], tests_from, broken)
        log(f"{m.name}: {o.status} ({len(o.caught_by)} tests, {o.wall_s:.0f} s)")
        return o

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(one, mutations))


# --------------------------------------------------------------------------- mutmut


def run_mutmut(src: Path, timeout_s: float, log: Callable[[str], None] = print) -> dict:
    """mutmut 3 on the modules of ``[tool.mutmut]`` (pyproject.toml), in a temporary copy;
    returns the counts per status and the surviving mutants' names."""
    if shutil.which("mutmut") is None and not _has_module("mutmut"):
        raise RuntimeError("mutmut is not installed: pip install 'mutmut>=3,<4' (the [bench] extra)")
    with tempfile.TemporaryDirectory(prefix="magbots-mutmut-") as tmp:
        root = copy_repo(src, Path(tmp) / "repo")
        env = _env(root)
        env.pop("PYTHONPATH")  # mutmut puts its mutants/ folder first on the path itself
        cmd = [sys.executable, "-m", "mutmut", "run", "--max-children", str(os.cpu_count() or 2)]
        log("mutmut: " + " ".join(cmd[2:]))
        t0 = time.perf_counter()
        try:
            run = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=timeout_s)
            status = "ok" if run.returncode == 0 else f"exit {run.returncode}"
            tail = (run.stdout + run.stderr).strip().splitlines()[-5:]
        except subprocess.TimeoutExpired:  # keep what was checked: mutmut stores each result
            status, tail = f"timeout after {timeout_s:.0f} s (partial: see 'not checked')", []
        results = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"], cwd=root,
                                 env=env, capture_output=True, text=True)
    counts: dict[str, int] = {}
    survivors: list[str] = []
    for line in results.stdout.splitlines():
        if ":" not in line:
            continue
        name, status = (s.strip() for s in line.rsplit(":", 1))
        counts[status] = counts.get(status, 0) + 1
        if status == "survived":
            survivors.append(name)
    return {"status": status, "wall_s": round(time.perf_counter() - t0, 1), "counts": counts,
            "survivors": survivors, "log_tail": tail}


def _has_module(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


_BAR = "\u01c1"  # mutmut's separator in method mutants: x<BAR>Class<BAR>method__mutmut_3


def _function_of(mutant: str) -> str:
    """magbots.physics.fluid.x_add__mutmut_61 -> magbots.physics.fluid.add"""
    module, _, rest = mutant.rpartition(".")
    name = rest.split("__mutmut_")[0]
    if name.startswith("x_"):
        name = name[2:]
    elif name.startswith("x" + _BAR):
        name = name[2:].replace(_BAR, ".")
    return f"{module}.{name}"


def mutmut_table(result: dict) -> str:
    lines = ["Code mutations (mutmut, the modules of `[tool.mutmut]` in pyproject.toml):", ""]
    if not result.get("counts"):
        return "\n".join([*lines, f"mutmut did not finish: {result.get('status')}"])
    counts = result["counts"]
    total = sum(counts.values())
    killed = counts.get("killed", 0) + counts.get("timeout", 0)
    lines += ["| status | mutants |", "| --- | --- |"]
    lines += [f"| {k} | {v} |" for k, v in sorted(counts.items())]
    lines += ["", f"{killed} of {total} mutants killed ({result['wall_s']:.0f} s, status "
              f"{result['status']}; \"no tests\": no selected test runs that function)."]
    by_function: dict[str, int] = {}
    for name in result.get("survivors", []):
        by_function[_function_of(name)] = by_function.get(_function_of(name), 0) + 1
    if by_function:
        lines += ["", "Surviving mutants per function (`mutmut show NAME` in a copy shows each; the "
                  "names are in the --json record):", "", "| function | survived |", "| --- | --- |"]
        lines += [f"| `{f}` | {n} |" for f, n in sorted(by_function.items())]
    return "\n".join(lines)


# --------------------------------------------------------------------------- command line


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m magbots.bench.mutation", description=__doc__.splitlines()[0])
    p.add_argument("--only", action="append", default=[], metavar="NAME",
                   help="run only the mutations whose name contains NAME (repeatable)")
    p.add_argument("--list", action="store_true", help="list the physical mutations and exit")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="mutations at a time")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, help="seconds per pytest run")
    p.add_argument("--full-suite", action="store_true",
                   help="run the whole suite against each mutation (slow; the 'before' table)")
    p.add_argument("--whole-files", action="store_true",
                   help="run every test of the files each mutation's selection points into")
    p.add_argument("--tests-from", type=Path, default=None, metavar="DIR",
                   help="use DIR/tests instead of the repository's tests (e.g. an older checkout)")
    p.add_argument("--section", default="after", help="the docs/mutation.md section to write (default after)")
    p.add_argument("--doc", type=Path, default=None,
                   help="the Markdown file to write (default docs/mutation.md)")
    p.add_argument("--no-doc", action="store_true", help="print the table; write no file")
    p.add_argument("--update-rows", action="store_true",
                   help="replace only the rows of the mutations run in the section's table (with --only)")
    p.add_argument("--json", type=Path, default=None, metavar="F.json", help="also write the JSON record")
    p.add_argument("--mutmut", action="store_true", help="also run mutmut on the pure physics modules")
    p.add_argument("--mutmut-only", action="store_true", help="run only mutmut")
    p.add_argument("--mutmut-timeout", type=float, default=3600.0,
                   help="seconds for the whole mutmut run; its results so far are kept")
    p.add_argument("--repo", type=Path, default=REPO, help="the work tree to mutate (default: this one)")
    args = p.parse_args(argv)

    mutations = [m for m in MUTATIONS if not args.only or any(s in m.name for s in args.only)]
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:40s} {m.path}: {m.what}")
        return 0
    if not mutations and not args.mutmut_only:
        print(f"no mutation matches {args.only}", file=sys.stderr)
        return 2
    log = lambda msg: print(f"[mutation] {msg}", file=sys.stderr, flush=True)  # noqa: E731
    doc = args.doc or args.repo / DOC
    record: dict = {"repo": str(args.repo)}
    if not args.mutmut_only:
        t0 = time.perf_counter()
        outcomes = run_physical(args.repo, mutations, args.jobs, args.timeout, args.full_suite,
                                args.tests_from, log, args.whole_files)
        wall = time.perf_counter() - t0
        if args.full_suite:
            mode = "the whole suite"
        elif args.whole_files or args.tests_from:
            mode = "every test of the files holding each mutation's tests"
        else:
            mode = "each mutation's own tests"
        title = f"Physical mutations, run against {mode} ({wall:.0f} s, {args.jobs} at a time):"
        text = table(outcomes, title)
        print(text)
        record["physical"] = [o.as_dict() for o in outcomes]
        if not args.no_doc:
            old = read_section(doc, args.section) if args.update_rows else None
            if old is not None:
                note = (f"Rows re-run with `--only` ({', '.join(o.mutation.name for o in outcomes)}; "
                        f"{mode}, {wall:.0f} s); the others as in the run above.")
                text = merge_rows(old, outcomes, note)
            write_section(doc, args.section, text)
    if args.mutmut or args.mutmut_only:
        result = run_mutmut(args.repo, args.mutmut_timeout, log)
        text = mutmut_table(result)
        print(text)
        record["mutmut"] = result
        if not args.no_doc:
            write_section(doc, f"{args.section}-mutmut", text)
    if args.json:
        from magbots.io import atomic_write_json

        atomic_write_json(args.json, record)
    physical = record.get("physical", [])
    holes = [o["mutation"] for o in physical if o["status"] in ("NOT CAUGHT", "stale patch", "error")
             or o["status"].startswith("CONTROL FAILED")]
    return 1 if holes else 0


if __name__ == "__main__":
    sys.exit(main())
