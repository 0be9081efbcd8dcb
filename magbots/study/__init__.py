"""Design studies: a space of designs (any scene key, any field or profile parameter),
named objectives and constraints, evaluated on a local process pool or a Ray cluster, every
finished evaluation appended to ``DIR/results.csv`` (``magbots study STUDY.toml``).

Modules: :mod:`~magbots.study.spec` (the study file), :mod:`~magbots.study.space` (grid and
optimizer parameters), :mod:`~magbots.study.objectives` (what an evaluation measures),
:mod:`~magbots.study.evaluate` (one design), :mod:`~magbots.study.backends` (where it runs),
:mod:`~magbots.study.table` (the results file), :mod:`~magbots.study.report` (Pareto front,
plot, pictures), :mod:`~magbots.study.runner` (the loop).
"""

from magbots.study.runner import StudyOutcome, run_study
from magbots.study.spec import StudySpec, load_study

__all__ = ["StudyOutcome", "StudySpec", "load_study", "run_study"]
