"""Shared fixtures.

``gl``: an OpenGL context is available. Probed once per session, with MuJoCo's own renderer
on a trivial model (outside magbots' code under test), so a rendering test is skipped only
where no context can be made at all; an error of magbots' renderer or video writer itself
fails its test instead of turning into a skip.
"""

import os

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
