"""
The ROS 2 linters on the whole package, ament_flake8 and ament_pep257, in their default setup.

ament_flake8 runs pycodestyle and pyflakes at 99 columns; ament_pep257 runs pydocstyle with the
ament convention (summary on the second line of a multi-line docstring, imperative mood, ...).
The two tests at the end check that the linters report a file that breaks their rules, so that a
missing tool or an empty path list cannot make the package tests pass.
"""

from pathlib import Path

from ament_flake8.main import main_with_errors as flake8_main
from ament_pep257.main import main as pep257_main
import pytest

ROOT = Path(__file__).resolve().parent.parent
PATHS = [str(ROOT / p) for p in ("affordance_ros", "test", "launch", "setup.py")]

BAD = '''"""Returns something
that spans lines"""
import os

def f(l):
    """The value."""
    return l + "''' + "x" * 120 + '''"
'''


def test_flake8_on_the_package():
    rc, errors = flake8_main(argv=PATHS)
    assert rc == 0, f"ament_flake8 found {len(errors)} problems:\n" + "\n".join(errors[:50])


def test_pep257_on_the_package(capsys):
    rc = pep257_main(argv=PATHS)
    out = capsys.readouterr().err
    assert rc == 0, "ament_pep257 found problems:\n" + out[-5000:]


@pytest.fixture
def bad_file(tmp_path):
    path = tmp_path / "bad.py"
    path.write_text(BAD)
    return str(path)


def test_flake8_reports_a_bad_file(bad_file):
    rc, errors = flake8_main(argv=[bad_file])
    codes = " ".join(errors)
    assert rc != 0
    for code in ("E501", "F401", "E741", "E302"):
        assert code in codes, (code, errors)


def test_pep257_reports_a_bad_file(bad_file, capsys):
    rc = pep257_main(argv=[bad_file])
    out = capsys.readouterr().err
    assert rc != 0
    for code in ("D213", "D400", "D401"):
        assert code in out, (code, out)
