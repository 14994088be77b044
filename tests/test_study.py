"""The study's measurements: lag, bias and where the error accrues, on trajectories with known answers."""

import numpy as np
import pytest

from ptl_mj.study import analysis
from ptl_mj.suite.phased import precise_trajectory


def _trajectory(actual, precise, dt):
    return {"t": np.arange(len(precise)) * dt, "theta": actual, "theta_precise": precise}


def _hand(theta):  # a stand-in kinematics: 1 m per rad on each axis
    return np.asarray(theta)


def test_lag_and_bias_of_a_delayed_copy():
    dt = 0.001
    precise = precise_trajectory((0.0, 0.0), (0.6, 1.2), 4000)
    delay = 150  # steps: 0.15 s behind
    actual = np.vstack([np.repeat(precise[:1], delay, axis=0), precise[:-delay]])
    out = analysis.analyse(_trajectory(actual, precise, dt), _hand)
    assert out["lag_s"] == pytest.approx([0.15, 0.15], abs=dt)
    assert out["signed_error_rad"] == pytest.approx([-150 * 0.6 / 4000, -150 * 1.2 / 4000], rel=0.03)
    assert out["final_bias_rad"] == pytest.approx([-150 * 0.6 / 4000, -150 * 1.2 / 4000])
    assert out["target_lag_s"] is None  # d = 1: no staircase to correlate with


def test_target_lag_follows_the_staircase_steps():
    dt = 0.001
    precise = precise_trajectory((0.0, 0.0), (0.6, 1.2), 4000)
    target = precise[np.minimum(4000, -(-np.arange(4001) // 400) * 400)]  # eq. 13, d = 400
    delay = 120
    actual = np.vstack([np.repeat(target[:1], delay, axis=0), target[:-delay]])
    out = analysis.analyse({**_trajectory(actual, precise, dt), "theta_target": target, "d": 400}, _hand)
    assert out["target_lag_s"] == pytest.approx([0.12, 0.12], abs=dt)


def test_a_controller_running_ahead_has_a_negative_lag():
    dt = 0.001
    precise = precise_trajectory((0.0, 0.0), (0.6, 1.2), 4000)
    ahead = np.vstack([precise[80:], np.repeat(precise[-1:], 80, axis=0)])
    out = analysis.analyse(_trajectory(ahead, precise, dt), _hand)
    assert out["lag_s"] == pytest.approx([-0.08, -0.08], abs=dt)


def test_error_per_second_shows_where_it_accrues():
    dt = 0.001
    precise = precise_trajectory((0.0, 0.0), (0.6, 1.2), 3000)
    actual = precise.copy()
    actual[1001:2001] += np.array([0.03, 0.04])  # 5 cm off during the second second only
    out = analysis.analyse(_trajectory(actual, precise, dt), _hand)
    assert out["hand_error_cm_per_s"] == pytest.approx([0.0, 5.0, 0.0])
    assert out["mean_hand_error_cm"] == pytest.approx(5.0 / 3)


@pytest.mark.slow  # renders figures
def test_report_table_and_figures_from_run_directories(tmp_path):
    import subprocess
    import sys

    from ptl_mj import rundir

    exp = tmp_path / "exp"
    for cell, errors in (("ptl_floor", (1.2, 1.4, 1.3)), ("qnet", (1.0,))):
        for seed, e in enumerate(errors):
            run = exp / f"{cell}-seed{seed}"
            run.mkdir(parents=True)
            rows = [{"iteration": k, "d": 100 // k, "allowed_error": 0.1, "actual_error": 0.1,
                     "mean_joint_error_rad": 0.1, "mean_hand_error_cm": e + 1 / k, "final_hand_error_cm": 0.5,
                     "mean_excitation": 0.3, "wall_s": 1.0} for k in (1, 2)]
            rundir.write_metrics(run / rundir.METRICS, rows)
    done = subprocess.run([sys.executable, "-m", "ptl_mj.study", str(exp), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "| `ptl_floor` | 3 | 2 | 1.800 [1.700, 1.900] |" in done.stdout
    assert "| `qnet` | 1 | 2 | 1.500 |" in done.stdout
    assert (tmp_path / "out" / "table.md").read_text() == done.stdout
    assert (tmp_path / "out" / "cells.png").stat().st_size > 0 and (tmp_path / "out" / "d.png").is_file()
    bad = subprocess.run([sys.executable, "-m", "ptl_mj.study", str(tmp_path / "nowhere"), "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("error: experiment directory not found")
