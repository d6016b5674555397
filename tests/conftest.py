import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "1")

import pytest


@pytest.fixture
def blind_detector():
    """A registered detector named "blind" that finds nothing, removed again after the test."""
    from openmoo.detect import _CACHE, DETECTORS, QueryResult

    class Blind:
        name, version = "blind", "0"

        def detect(self, image, queries):
            return [QueryResult(i, []) for i in range(len(queries))]

    DETECTORS["blind"] = lambda **kw: Blind()
    yield "blind"
    DETECTORS.pop("blind")
    _CACHE.pop("blind", None)


try:  # fuzz tests draw the same examples on every run: a CI verdict does not depend on luck
    from hypothesis import settings

    settings.register_profile("openmoo", derandomize=True, database=None)
    settings.load_profile("openmoo")
except ImportError:
    pass


@pytest.fixture
def moo(capsys):
    """`moo ARGV` in this process: (exit code, stderr); argparse's own exits count as exit codes."""
    from openmoo.cli import main

    def run(argv: list[str]) -> tuple[int, str]:
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
        return code, capsys.readouterr().err

    return run
