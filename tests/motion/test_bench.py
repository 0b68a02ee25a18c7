"""The PTP benchmark command on a few pairs: seeded, strict JSON, physics in the records."""

import json

from passivearm.motion.bench import main, sample_pairs


def test_sampling_is_seeded_and_in_the_workspace():
    a, b = sample_pairs(50, 3), sample_pairs(50, 3)
    assert a == b and a != sample_pairs(50, 4)
    for start, branch, goal in a:
        assert branch in (-1, 1)
        assert (start[0] ** 2 + start[1] ** 2) ** 0.5 <= 0.6
        assert (goal[0] ** 2 + goal[1] ** 2) ** 0.5 <= 0.6


def test_bench_writes_the_summary(tmp_path, capsys):
    """Both pairs of seed 0 reach their goals (the benchmark's 1000 / 1000, docs/motion.md):
    a run that fails every pair fails here; the records hold the physics of each success;
    the progress line is on stderr, one per pair (off a terminal: one per tenth)."""
    out = tmp_path / "b.json"
    assert main(["--n", "2", "--seed", "0", "--workers", "1", "--out", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["n"] == 2 and len(s["records"]) == 2
    assert s["config"]["torque_limit_Nm"] == 30.0
    assert s["successes"] == 2 and s["success_rate"] == 1.0 and not s["failures"]
    for r in s["records"]:
        assert r["success"] and "error" not in r
        assert r["tip_error"] < 1e-4 and r["max_speed"] < 1e-3
        assert 0.0 < r["peak_torque"] <= 30.0 and r["time_to_goal"] > 0.0
    assert 0.0 < s["time_to_goal_median_s"] <= s["time_to_goal_p95_s"] < 30.0
    err = capsys.readouterr().err.splitlines()
    assert [ln.split("]")[1].split()[0] for ln in err] == ["0/2", "1/2", "2/2"]
    assert err[-1].endswith("2 reached")


def test_a_failing_pair_is_counted_as_a_failure(tmp_path, capsys):
    """The same seed under a torque limit no goto can keep: every pair fails, and the
    summary says so (the success count is read from the runs, not assumed); --quiet prints
    no progress."""
    out = tmp_path / "f.json"
    assert main(["--n", "2", "--seed", "0", "--workers", "1", "--out", str(out),
                 "--torque-limit", "0.01", "--time-limit", "0.5", "--quiet"]) == 0
    s = json.loads(out.read_text())
    assert s["successes"] == 0 and len(s["failures"]) == 2
    assert capsys.readouterr().err == ""
