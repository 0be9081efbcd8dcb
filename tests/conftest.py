"""Shared fixtures.

``gl``: an OpenGL context is available. Probed once per session, with MuJoCo's own renderer
on a trivial model (outside magbots' code under test), so a rendering test is skipped only
where no context can be made at all; an error of magbots' renderer or video writer itself
fails its test instead of turning into a skip.
"""

import os
from typing import NamedTuple

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "mutation_runner: runs the mutation check's runner on one mutation (a few seconds)"
    )


@pytest.fixture(scope="session")
def gl() -> None:
    import mujoco

    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><light pos='0 0 1'/><geom type='sphere' size='0.1'/></worldbody></mujoco>"
    )
    try:
        renderer = mujoco.Renderer(model, 16, 16)
    except Exception as err:  # no libEGL / OSMesa, no device: no context on this machine
        pytest.skip(f"cannot create an OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {err}")
    try:
        renderer.update_scene(mujoco.MjData(model))
        renderer.render()
    except Exception as err:
        backend = os.environ.get("MUJOCO_GL")
        pytest.skip(f"an OpenGL context was created but cannot render (MUJOCO_GL={backend}): {err}")
    finally:
        renderer.close()


class EnergySolve(NamedTuple):
    """One recorded energy solve (the energy_solves fixture)."""

    field_y_T: float
    converged: bool
    iterations: int
    turn: bool


@pytest.fixture
def energy_solves(monkeypatch):
    """``record(solver, change=None)``: from then on every energy solve of the
    PlanarStaticSolver ``solver`` (one per field step) is appended to the list it returns as
    an EnergySolve (field along y in T, converged, Newton iterations, turn), taken when the
    solve returns; ``change(solution, calls)`` may alter each solution first (e.g. mark one
    failed)."""

    def record(solver, change=None):
        calls: list[EnergySolve] = []
        solve = solver.energy_newton.solve

        def recorded(q0, field_T, *args, turn=True, **kwargs):
            sol = solve(q0, field_T, *args, turn=turn, **kwargs)
            if change is not None:
                change(sol, calls)
            calls.append(EnergySolve(float(field_T[1]), bool(sol.converged), int(sol.iterations), turn))
            return sol

        monkeypatch.setattr(solver.energy_newton, "solve", recorded)
        return calls

    return record
