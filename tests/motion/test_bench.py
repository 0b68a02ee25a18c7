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


def test_bench_writes_the_summary(tmp_path):
    out = tmp_path / "b.json"
    assert main(["--n", "2", "--seed", "0", "--workers", "1", "--out", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["n"] == 2 and len(s["records"]) == 2
    assert s["config"]["torque_limit_Nm"] == 30.0
    for r in s["records"]:
        if r["success"]:
            assert r["tip_error"] < 1e-4 and r["max_speed"] < 1e-3
            assert r["peak_torque"] <= 30.0
    assert 0.0 <= s["success_rate"] <= 1.0
