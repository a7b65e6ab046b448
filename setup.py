"""Build step that ``pyproject.toml`` cannot say: the report's docs travel in the wheel.

``formation-dfd paper`` quotes the decisions argued in ``docs/*.md``
(:mod:`formation_dfd.report.decisions`). In a checkout it reads them from ``docs/``; a wheel
carries a copy in ``formation_dfd/report/docs/``, made here from the sdist's ``docs/``
(``MANIFEST.in`` puts them there), so that an install without the repository quotes them too.
An editable install reads the checkout's and gets no copy.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


class BuildWithDocs(build_py):
    """``build_py`` plus a copy of the report's doc pages into the built package."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            return
        from importlib.util import module_from_spec, spec_from_file_location

        # DOC_FILES from its one place, without importing the package (its dependencies may
        # not be installed in the build environment).
        spec = spec_from_file_location(
            "_decisions", ROOT / "src" / "formation_dfd" / "report" / "decisions.py"
        )
        module = module_from_spec(spec)
        spec.loader.exec_module(module)
        target = Path(self.build_lib) / "formation_dfd" / "report" / "docs"
        target.mkdir(parents=True, exist_ok=True)
        for name in module.DOC_FILES:
            self.copy_file(str(ROOT / "docs" / name), str(target / name))


setup(cmdclass={"build_py": BuildWithDocs})
