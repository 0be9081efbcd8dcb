"""Only what pyproject.toml cannot say: ship ``magbots_gymnasium_hook.pth`` at the top of
site-packages, in wheels and in editable installs, so that ``gymnasium.make("magbots/...")``
works with no explicit import of magbots (Gymnasium 1.x reads no plugin entry points).
Everything else is in pyproject.toml."""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.editable_wheel import editable_wheel

PTH = "magbots_gymnasium_hook.pth"
PTH_BYTES = (Path(__file__).parent / PTH).read_bytes()


class BuildPyWithPth(build_py):
    """Regular wheels: the .pth lands at the root of the wheel (= site-packages)."""

    def run(self):
        super().run()
        self.copy_file(PTH, str(Path(self.build_lib, PTH)))

    def get_outputs(self, include_bytecode=True):
        return [*super().get_outputs(include_bytecode), str(Path(self.build_lib, PTH))]


class _StrategyWithPth:
    """Wraps setuptools' editable strategy and adds the .pth to the editable wheel."""

    def __init__(self, inner):
        self.inner = inner

    def __enter__(self):
        self.inner.__enter__()
        return self

    def __exit__(self, *exc):
        return self.inner.__exit__(*exc)

    def __call__(self, wheel, files, mapping):
        self.inner(wheel, files, mapping)
        wheel.writestr(PTH, PTH_BYTES)


class EditableWheelWithPth(editable_wheel):
    """Editable installs (pip install -e .). ``_select_strategy`` is setuptools-internal: if a
    future setuptools drops it, the editable install still works, only without the hook
    (then ``import magbots.gym`` registers the ids)."""

    def _select_strategy(self, *args, **kwargs):
        return _StrategyWithPth(super()._select_strategy(*args, **kwargs))


setup(cmdclass={"build_py": BuildPyWithPth, "editable_wheel": EditableWheelWithPth})
