"""Fixtures of the service tests (helpers in ``service_support``, importable from the tests)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from service_support import Launcher, Reasoner, copy_theories  # noqa: E402


@pytest.fixture()
def start_reasoner(tmp_path: Path) -> Iterator[Callable[..., Reasoner]]:
    """Factory of reasoner processes for one test; all stopped at teardown."""
    launcher = Launcher(tmp_path)
    try:
        yield launcher.start
    finally:
        launcher.close()


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Reasoner]:
    """One reasoner for a module's read-only tests: pour, drain, scrape and a broken file."""
    base = tmp_path_factory.mktemp("shared")
    folder = copy_theories(base / "theories")
    (folder / "broken.dfl").write_text("r1: SourceRole(?s) => P_moveUp(?s\n")
    launcher = Launcher(base)
    try:
        yield launcher.start(folder)
    finally:
        launcher.close()
