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
