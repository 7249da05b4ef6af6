"""`lila bench loop` reports its numbers (the speed targets are read from it, not asserted as timings)."""
import json


def test_bench_loop_reports(cli):
    res = cli("lila", "bench", "loop", "--steps", "3000", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert {"loop_hz", "realtime_factor", "controller_p50_ms", "controller_p99_ms", "safety_p99_ms"} <= set(out)
    assert out["steps"] == 3000 and out["loop_hz"] > 0 and out["realtime_factor"] > 1
    assert 0 < out["controller_p50_ms"] <= out["controller_p99_ms"]


def test_bench_unknown_robot_is_a_config_error(cli):
    res = cli("lila", "bench", "loop", "--robot", "nope", "--json")
    assert res.returncode == 2 and "unknown robot 'nope'" in res.stderr and res.stdout == ""
