"""The benchmark scripts run (tiny sizes); they assert their own cross-checks, never timings."""

from affordance_ros.bench import core


def test_core_benchmark_runs(capsys):
    assert core.main(["--sizes", "2000", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "| 2,000 |" in out and "Dempster, two grids" in out


def test_affordance_benchmark_runs(capsys, tmp_path):
    """
    One repeat of the evaluator and fusion benchmark on the kitchen (no memory part).

    It runs, reports every affordance and saves its plot.
    """
    from affordance_ros.affordances.hierarchy import Hierarchy
    from affordance_ros.bench import affordances

    plot = tmp_path / "times.png"
    assert affordances.main(["--repeats", "1", "--skip-memory", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert (
        "| both (a new scene from primitives to every grid) |" in out
        and "fusion: one observation" in out
    )
    for name in Hierarchy.from_yaml().order:
        assert f"| {name} | " in out
    assert plot.stat().st_size > 10_000


def test_pilot_console_benchmark_runs(capsys):
    """
    A belief grid through DDS, the console and its gate to a protocol client (tiny size.

    no timing checked).
    """
    from affordance_ros.bench import pilot_console

    assert (
        pilot_console.main(["--poses", "2000", "--repeats", "2", "--timeout", "30", "--browser"])
        == 0
    )
    out = capsys.readouterr().out
    assert out.count("| 2,000 | ") == 2


def test_fingerprint_compare_names_what_differs():
    from affordance_ros.bench.fingerprint import compare

    a = {"primitives": {"Plane 1": "aa"}, "visual": {"support": "bb"}, "joint": {"lift": "cc"}}
    assert compare(a, a) == []
    b = {**a, "visual": {"support": "bx"}, "joint": {"lift": "cc", "push": "dd"}}
    assert compare(a, b) == ["visual: support differs", "joint: names differ (['push'])"]


def test_fingerprint_baseline_sees_a_changed_rule(tmp_path, capsys):
    """
    The comparison against a copy whose support rule certainty differs.

    Identical primitives, a different support grid, exit 1.
    """
    import shutil
    from pathlib import Path

    from affordance_ros.bench import fingerprint

    repo = Path(fingerprint.__file__).resolve().parents[2]
    copy = tmp_path / "tree"
    copy.mkdir()
    for part in ("affordance_ros", "config", "msg_defs"):
        shutil.copytree(repo / part, copy / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(repo / "package.xml", copy)
    cfg = copy / "config" / "affordances.yaml"
    text = cfg.read_text()
    assert "certainty: 0.6" in text
    cfg.write_text(text.replace("certainty: 0.6", "certainty: 0.65", 1))
    assert fingerprint.main(["--baseline", str(copy), "--rounds", "1"]) == 1
    out = capsys.readouterr().out
    assert "DIFFERENT" in out and "visual: support differs" in out
    assert "primitives:" not in out.split("DIFFERENT")[1]
