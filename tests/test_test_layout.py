"""The test tree itself: every test module's basename is unique.

pytest's default import mode imports each test module by its basename (the test folders are
not packages), so two ``test_table.py`` in different folders stop the whole collection (it
happened: tests/report and tests/telemetry).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

TESTS = Path(__file__).parent


def test_every_test_module_has_a_basename_of_its_own():
    names = Counter(p.name for p in TESTS.rglob("test_*.py"))
    assert [name for name, n in names.items() if n > 1] == []
