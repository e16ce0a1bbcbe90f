"""The benchmark scripts run (tiny sizes); they assert their own cross-checks, never timings."""
from affordance_ros.bench import core


def test_core_benchmark_runs(capsys):
    assert core.main(["--sizes", "2000", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "| 2,000 |" in out and "Dempster, two grids" in out
