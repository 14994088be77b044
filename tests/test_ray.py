"""Experiments on Ray Tune (``ptl_mj.learn.ray_backend``): the same files and metrics as the local
backend, a search from a TOML file, a killed worker, a killed driver, bad input before anything
starts, and a two-node cluster rehearsed on this machine.

Every Ray here has its own temporary directory (``RAY_TMPDIR``) and is shut down (``ray.shutdown()``)
or stopped (the node processes, by their process group) when its test ends.
"""

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ptl_mj import rundir
from ptl_mj.learn import cli, experiment, train

pytestmark = pytest.mark.slow  # see tests/conftest.py

ROOT = Path(__file__).resolve().parents[1]
needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="the ray extra is not installed")

GRID = """[experiment]
configs = ["ptl_noise"]
seeds = [3]
threads = 2
checkpoint_every = 1
[experiment.overrides]
iterations = 3
task.duration = 0.2
[experiment.grid]
task.kappa = [0.0, 0.05]
"""


def strip(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def write(tmp_path, text, name="exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def assert_same_runs(a: Path, b: Path, names) -> None:
    """Two run directories alike in every file: metrics but wall_s, config, trajectory, network."""
    for name in names:
        assert strip(rundir.read_metrics(a / name)) == strip(rundir.read_metrics(b / name)), name
        assert (a / name / rundir.CONFIG).read_bytes() == (b / name / rundir.CONFIG).read_bytes(), name
        ta, tb = (rundir.load_trajectory(d / name / rundir.TRAJECTORY) for d in (a, b))
        for key in rundir.TRAJECTORY_KEYS:
            np.testing.assert_array_equal(ta[key], tb[key], err_msg=f"{name}: {key}")
        na = rundir.read_checkpoint(a / name / rundir.CHECKPOINT)["learner"]["net"]
        nb = rundir.read_checkpoint(b / name / rundir.CHECKPOINT)["learner"]["net"]
        assert na.keys() == nb.keys() and all(np.array_equal(na[k], nb[k]) for k in na), name


@pytest.fixture(scope="module")
def ray_tmp():
    """A short temporary directory of our own for Ray's sockets and logs."""
    path = Path(tempfile.mkdtemp(prefix="ptlray-", dir="/tmp"))
    old = os.environ.get("RAY_TMPDIR")
    os.environ["RAY_TMPDIR"] = str(path)
    try:
        yield path
    finally:
        if old is None:
            os.environ.pop("RAY_TMPDIR", None)
        else:
            os.environ["RAY_TMPDIR"] = old
        shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def local_ray(ray_tmp):
    """One Ray of 2 CPUs for this module's in-process sweeps (each sweep starts its own workers)."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
             object_store_memory=256 * 2**20)
    try:
        yield ray
    finally:
        ray.shutdown()


def env_for(ray_tmp) -> dict:
    return dict(os.environ, RAY_TMPDIR=str(ray_tmp), PYTHONPATH=str(ROOT))


# -- same results, whatever the backend

@needs_ray
def test_ray_backend_equals_local_bit_for_bit(tmp_path, local_ray, capsys):
    from ptl_mj.learn import ray_backend

    exp = experiment.load(write(tmp_path, GRID))
    local = experiment.run(exp, tmp_path / "local", progress=False)
    on_ray = ray_backend.run(exp, tmp_path / "ray", progress=True)
    names = [d for d, _ in experiment.runs(exp)]
    assert names == ["ptl_noise-kappa=0.0-seed3", "ptl_noise-kappa=0.05-seed3"]
    assert_same_runs(tmp_path / "local", tmp_path / "ray", names)  # trained in chunks of 1 iteration on Ray
    assert on_ray["methods"] == local["methods"]
    assert json.loads((tmp_path / "ray" / "summary.json").read_text())["methods"] == local["methods"]
    assert set(on_ray["nodes"]) == set(names) and on_ray["backend"] == "ray"
    err = capsys.readouterr().err
    assert "[1/2] ptl_noise-kappa=" in err and "[2/2] ptl_noise-kappa=" in err and "mean hand error" in err
    # Only our own lines are asserted: what Ray or Tune print differs between their versions.
    assert (tmp_path / "ray" / ray_backend.LOG).is_file()


@needs_ray
@pytest.mark.slow
def test_search_from_a_toml_file_with_a_budget(tmp_path, local_ray):
    from ptl_mj.learn import ray_backend

    path = write(tmp_path, """[experiment]
configs = ["ptl_noise"]
seeds = [0, 1]
[experiment.overrides]
iterations = 3
task.duration = 0.2
[experiment.search]
budget = 3
algorithm = "random"
scheduler = "asha"
grace_period = 1
reduction_factor = 2
[experiment.search.space]
"qnet.lr" = { loguniform = [0.05, 1.0] }
"qnet.hidden" = { choice = [[16], [8, 8]] }
""")
    exp = experiment.load(path)
    summary = ray_backend.run(exp, tmp_path / "out", progress=False)
    trials = summary["search"]["trials"]
    assert len(trials) == 3 and all(t["error"] is None for t in trials)
    assert summary["search"]["best"] == min(trials, key=lambda t: t["mean_hand_error_cm"])
    base = dict(experiment.search_base(exp))
    for t in trials:  # each trial's runs are on disk, trained at its parameters, its metric their median
        runs = [tmp_path / "out" / f"{t['trial']}-seed{s}" for s in exp["seeds"]]
        lasts = [rundir.read_metrics(r)[-1] for r in runs]
        assert all(last["iteration"] == t["iteration"] for last in lasts)
        assert t["mean_hand_error_cm"] == float(np.median([last["mean_hand_error_cm"] for last in lasts]))
        assert t["params"]["qnet.hidden"] in ([16], [8, 8]) and 0.05 <= t["params"]["qnet.lr"] <= 1.0
    best = summary["search"]["best"]
    cfg = experiment.trial_config(base[0], best["params"])
    cfg = train.configs.with_overrides(cfg, {"iterations": best["iteration"]}, source="check")
    train.train(cfg, tmp_path / "again", progress=False)
    assert strip(rundir.read_metrics(tmp_path / "again")) == \
        strip(rundir.read_metrics(tmp_path / "out" / f"{best['trial']}-seed0"))


# -- faults

def _trial_workers(pid: int) -> list:
    import psutil

    return [p for p in psutil.Process(pid).children(recursive=True)
            if any("ImplicitFunc" in part for part in (p.cmdline() or [""])[:1])]


@needs_ray
@pytest.mark.slow
def test_killed_worker_restarts_its_trial_from_the_last_checkpoint(tmp_path, local_ray):
    from ptl_mj.learn import ray_backend

    exp = experiment.load(write(tmp_path, GRID.replace("iterations = 3", "iterations = 12")
                                .replace("task.kappa = [0.0, 0.05]", "task.kappa = [0.05]")))
    (name, cfg), = experiment.runs(exp)
    train.train(cfg, tmp_path / "alone" / name, progress=False)
    result = {}
    sweep = threading.Thread(target=lambda: result.update(ray_backend.run(exp, tmp_path / "ray", progress=False)))
    sweep.start()
    trial_dir = tmp_path / "ray" / ray_backend.TUNE_DIR / name
    killed = None
    deadline = time.monotonic() + 600  # Ray's workers run at a low priority: on a busy machine they wait
    while killed is None and sweep.is_alive() and time.monotonic() < deadline:
        if list(trial_dir.glob("checkpoint_*")) and any(
                int(c.name.rsplit("_", 1)[1]) >= 2 for c in trial_dir.glob("checkpoint_*")):
            workers = _trial_workers(os.getpid())
            if workers:
                killed = workers[0].pid
                os.kill(killed, signal.SIGKILL)  # the Ray worker running the trial, not the driver
        time.sleep(0.02)
    sweep.join(timeout=600)
    assert killed is not None, "the trial finished before its worker could be killed"
    assert not sweep.is_alive() and result["restarts"] >= 1
    assert_same_runs(tmp_path / "alone", tmp_path / "ray", [name])
    reported = [json.loads(line)["iteration"] for line in (trial_dir / "result.json").read_text().splitlines()]
    assert reported.count(1) == 1 and reported[-1] == 12  # resumed from a checkpoint, not from iteration 1


def _cli(args, ray_tmp, **kw):
    return subprocess.Popen([sys.executable, "-m", "ptl_mj.train", *args], cwd=ROOT, env=env_for(ray_tmp),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def _stop_group(proc) -> None:
    """End a process we started and everything it started (its own session), by process group id."""
    with_group = proc.pid
    try:
        os.killpg(with_group, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            os.killpg(with_group, 0)
        except ProcessLookupError:
            return
        time.sleep(0.2)
    raise AssertionError(f"processes of group {with_group} outlived SIGKILL")


@needs_ray
@pytest.mark.slow
def test_killed_driver_resumes_the_sweep_skipping_finished_runs(tmp_path, ray_tmp):
    path = write(tmp_path, GRID.replace("seeds = [3]", "seeds = [0, 1, 2]").replace("threads = 2", "threads = 1")
                 .replace("iterations = 3", "iterations = 10")
                 .replace("task.kappa = [0.0, 0.05]", "task.kappa = [0.05]"))
    exp = experiment.load(path)
    names = [d for d, _ in experiment.runs(exp)]
    experiment.run(exp, tmp_path / "local", progress=False)
    out = tmp_path / "ray"
    driver = _cli(["--config", str(path), "--backend", "ray", "--out", str(out)], ray_tmp)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and driver.poll() is None:
        finished = [n for n in names if (out / n / rundir.METRICS).is_file()]
        begun = [c for n in names for c in (out / "tune" / n).glob("checkpoint_*")
                 if n not in finished]
        if finished and begun:
            break
        time.sleep(0.05)
    assert driver.poll() is None, f"the sweep ended before the driver was killed: {driver.communicate()}"
    os.kill(driver.pid, signal.SIGKILL)  # the driver only; then the Ray it started, by its process group
    _stop_group(driver)
    done_before = {n: rundir.read_metrics(out / n) for n in names if (out / n / rundir.METRICS).is_file()}
    assert 1 <= len(done_before) < len(names)
    resumed = _cli(["--config", str(path), "--backend", "ray", "--out", str(out), "--resume"], ray_tmp)
    stdout, stderr = resumed.communicate(timeout=300)
    _stop_group(resumed)
    assert resumed.returncode == 0, stderr
    assert_same_runs(tmp_path / "local", out, names)
    for name, rows in done_before.items():  # a finished run is not trained again: its measured times stay
        assert rundir.read_metrics(out / name) == rows, name
    assert json.loads((out / "summary.json").read_text())["methods"] == \
        json.loads((tmp_path / "local" / "summary.json").read_text())["methods"]


# -- bad input: a clear error before anything starts

def _main(capsys, *args) -> tuple[int, str]:
    code = cli.main(list(args))
    return code, capsys.readouterr().err


def test_ray_not_installed_names_the_extra(tmp_path):
    code = ("import sys; sys.modules['ray'] = None  # import ray raises ImportError\n"
            "from ptl_mj.learn import cli; sys.exit(cli.main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", code, "--config", str(write(tmp_path, GRID)), "--backend", "ray",
                           "--out", str(tmp_path / "o")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "pip install 'ptl-mj[ray]'" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "o").exists()


@needs_ray
def test_unreachable_address_is_an_error_before_anything_starts(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, err = _main(capsys, "--config", str(write(tmp_path, GRID)), "--address", f"127.0.0.1:{port}",
                      "--out", str(tmp_path / "o"))
    assert code == 2 and err.startswith("error: ") and f"127.0.0.1:{port}" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
    code, err = _main(capsys, "--config", str(write(tmp_path, GRID)), "--address", "nohost",
                      "--out", str(tmp_path / "o"))
    assert code == 2 and "HOST:PORT" in err


@pytest.mark.parametrize("table, says", [
    ('[experiment.search]\nbudget = 2\n[experiment.search.space]\n"qnet.lrate" = { uniform = [0.1, 1.0] }\n',
     "'qnet.lrate'"),
    ("[experiment.search]\nbudget = 0\n[experiment.search.space]\n\"qnet.lr\" = { uniform = [0.1, 1.0] }\n",
     "budget"),
    ("[experiment.grid]\n", "experiment.grid is empty"),
    ("[experiment.grid]\ntask.kappa = []\n", "task.kappa must be a non-empty list"),
    ('[experiment.search]\nbudget = 2\n[experiment.search.space]\n"qnet.lr" = { loguniform = [0.0, 1.0] }\n',
     "low > 0"),
])
def test_bad_sweep_input_is_one_error_line_before_anything_starts(tmp_path, capsys, table, says):
    path = write(tmp_path, '[experiment]\nconfigs = ["ptl_noise"]\nseeds = [0]\n' + table)
    code, err = _main(capsys, "--config", str(path), "--backend", "ray", "--out", str(tmp_path / "o"))
    assert code == 2 and err.startswith("error: ") and says in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()


@needs_ray
def test_a_bad_run_among_good_ones_stops_the_sweep_before_ray_starts(tmp_path, capsys):
    path = write(tmp_path, GRID.replace("task.kappa = [0.0, 0.05]", "task.duration = [0.2, 0.2005]"))
    code, err = _main(capsys, "--config", str(path), "--backend", "ray", "--out", str(tmp_path / "o"))
    assert code == 2 and "duration" in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()


# -- two machines, rehearsed on one

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_node(args, temp_dir, ray_tmp):
    ray = str(Path(sys.executable).with_name("ray"))
    return subprocess.Popen([ray, "start", "--block", "--num-cpus", "1", "--temp-dir", str(temp_dir),
                             "--object-store-memory", str(100 * 2**20), "--disable-usage-stats", *args],
                            env=env_for(ray_tmp), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _wait_for_nodes(address: str, count: int, ray_tmp, timeout=120) -> None:
    code = (f"import ray, time\nray.init(address={address!r}, log_to_driver=False, configure_logging=False)\n"
            f"t = time.monotonic()\nwhile sum(n['Alive'] for n in ray.nodes()) < {count} and "
            f"time.monotonic() - t < {timeout}:\n    time.sleep(0.5)\n"
            f"print(sum(n['Alive'] for n in ray.nodes()))\nray.shutdown()\n")
    done = subprocess.run([sys.executable, "-c", code], env=env_for(ray_tmp), capture_output=True, text=True,
                          timeout=timeout + 60)
    assert done.stdout.strip().endswith(str(count)), done.stderr[-2000:]


@needs_ray
@pytest.mark.slow
def test_two_node_cluster_runs_a_sweep_through_address(tmp_path, ray_tmp):
    path = write(tmp_path, GRID.replace("seeds = [3]", "seeds = [0, 1]").replace("checkpoint_every = 1\n", "")
                 .replace("iterations = 3", "iterations = 40").replace("duration = 0.2", "duration = 10.0"))
    # 4 runs, each long enough (400,000 steps, 5 s or more) that the first worker cannot take all
    # four while the second node's worker starts (Tune gives a free worker the next trial)
    exp = experiment.load(path)
    names = [d for d, _ in experiment.runs(exp)]
    experiment.run(exp, tmp_path / "local", progress=False)
    port = _free_port()
    address = f"127.0.0.1:{port}"
    head_dir, node_dir = (Path(tempfile.mkdtemp(prefix=p, dir="/tmp")) for p in ("ptlhead-", "ptlnode-"))
    head = _ray_node(["--head", "--port", str(port), "--node-ip-address", "127.0.0.1", "--include-dashboard",
                      "false"], head_dir, ray_tmp)
    nodes = [head]
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline and head.poll() is None, "the head did not start"
                time.sleep(0.5)
        nodes.append(_ray_node(["--address", address, "--node-ip-address", "127.0.0.1"], node_dir, ray_tmp))
        _wait_for_nodes(address, 2, ray_tmp)
        sweep = _cli(["--config", str(path), "--address", address, "--out", str(tmp_path / "ray")], ray_tmp)
        stdout, stderr = sweep.communicate(timeout=400)
        assert sweep.returncode == 0, stderr[-3000:]
        summary = json.loads((tmp_path / "ray" / "summary.json").read_text())
        assert summary["cpus"] == 2 and sorted(summary["nodes"]) == sorted(names)
        assert len(set(summary["nodes"].values())) == 2, stderr[-3000:]  # both nodes ran trials
        assert_same_runs(tmp_path / "local", tmp_path / "ray", names)
    finally:
        for node in reversed(nodes):  # the worker node, then the head
            node.send_signal(signal.SIGTERM)
            try:
                node.wait(timeout=60)
            except subprocess.TimeoutExpired:
                pass
            _stop_group(node)
        for d in (head_dir, node_dir):
            shutil.rmtree(d, ignore_errors=True)
    for node in nodes:  # both nodes stopped, with every process they started
        assert node.poll() is not None
        with pytest.raises(ProcessLookupError):
            os.killpg(node.pid, 0)
