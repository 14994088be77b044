"""Experiments on Ray Tune: the plan of :mod:`ptl_mj.learn.experiment` as trials, on one machine or a cluster.

``python -m ptl_mj.train --config EXP --backend ray`` starts Ray on this machine (``threads`` CPUs);
``--address HOST:PORT`` joins a running cluster (``ray start --head`` on one machine, ``ray start
--address HOST:PORT`` on the others). Ray Tune schedules the trials; this module only says what a
trial is and where its files go:

- a grid experiment (or the paper's) is one trial per run, ``tune.grid_search`` over the run names;
- a search is ``budget`` trials drawn by Optuna's TPE (``OptunaSearch``) or at random
  (``BasicVariantGenerator``) from the space, each training the experiment's seeds, optionally
  stopped early by ASHA on the iteration count; a trial's metric is the median over its seeds.

A trial trains its runs with :func:`ptl_mj.learn.train.train` in a directory of its own node, in
chunks of iterations (``train`` with ``resume``; the results do not depend on the chunks, tested),
and after each chunk reports its metrics with the run directories as its Tune checkpoint. Tune
keeps the checkpoints in ``storage_path`` (default ``OUT/tune``; on a cluster a shared filesystem
path or an object-store URI given by ``--storage``). A worker killed mid-run: Tune restarts the
trial from its last checkpoint (``FailureConfig(max_failures=3)``). The driver copies each
finished trial's runs into ``OUT/<run>`` at once (the same layout as local runs), so a driver
killed mid-sweep loses nothing finished, and ``--resume`` continues the sweep (``Tuner.restore``).
Progress is one line per finished trial and an aggregate bar; Ray's own logs go to ``OUT/ray.log``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import shutil
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from dm_control.rl.control import PhysicsError

from ptl_mj import rundir
from ptl_mj.files import TEMP_PREFIX, write_json
from ptl_mj.learn import config as configs
from ptl_mj.learn import experiment, train
from ptl_mj.progress import Progress

try:
    from ray.tune import Callback as TuneCallback
except ImportError:  # without the extra: require_ray() says which to install
    TuneCallback = object

EXTRA = "pip install 'ptl-mj[ray]'"
TUNE_DIR = "tune"  # OUT/tune: Ray Tune's experiment state and checkpoints (the default storage_path)
LOG = "ray.log"  # OUT/ray.log: Ray's and Ray Tune's log records
MAX_FAILURES = 3  # restarts of a trial whose worker died
CHECKPOINT_STEPS = 2_000_000  # default learner steps between checkpoints (about 30 s of one core)
DIVERGED = (FloatingPointError, PhysicsError)  # a run that fails so fails again: no retry


WEIGHT_LIMIT = 1e12  # |weight| beyond this: the network diverged (trained weights are of order 1-10)


def divergence(out: Path) -> str | None:
    """Why the run in ``out`` diverged (a metric of its last iteration or a network weight not
    finite, or a weight beyond :data:`WEIGHT_LIMIT`), or None: such a run is a failed trial,
    whatever its metrics would make of it."""
    rows = rundir.read_metrics(out)
    if rows:
        bad = [k for k, v in rows[-1].items() if k in experiment.METRICS and not math.isfinite(v)]
        if bad:
            return f"diverged: {', '.join(bad)} not finite at iteration {int(rows[-1]['iteration'])}"
    path = out / rundir.CHECKPOINT
    if path.is_file():
        net = rundir.read_checkpoint(path)["learner"].get("net", {})
        for name, tensor in net.items():
            values = tensor.detach().double().abs()
            if values.numel() and not (values <= WEIGHT_LIMIT).all():  # NaN fails the comparison too
                largest = values.nan_to_num(math.inf).max().item()
                return f"diverged: network weight {name} reaches {largest:.3g} (limit {WEIGHT_LIMIT:g})"
    return None


class BackendError(RuntimeError):
    """Ray cannot be used as asked (not installed, no cluster at the address); nothing started."""


def require_ray(algorithm: str | None = None):
    """Import Ray Tune (and Optuna for ``algorithm = "optuna"``), or say which extra installs them."""
    try:
        import ray
        from ray import tune  # noqa: F401
    except ImportError:
        raise BackendError(f"the Ray backend needs Ray Tune, which is not installed: {EXTRA}") from None
    if algorithm == "optuna":
        try:
            import optuna  # noqa: F401
        except ImportError:
            raise BackendError(f"experiment.search.algorithm = 'optuna' needs Optuna, which is not installed: "
                               f"{EXTRA} (or algorithm = 'random')") from None
    return ray


def check_address(address: str | None) -> None:
    """Refuse an address no Ray cluster answers at (a TCP connection within 5 s), before anything starts."""
    if address is None or address == "auto":
        return
    if address.startswith("ray://"):
        raise BackendError(f"--address {address}: Ray Client addresses are not supported; run the command on a "
                           "node of the cluster with --address HOST:PORT (the head's GCS port, 6379 by default)")
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise BackendError(f"--address {address!r} is not HOST:PORT (for example 192.168.1.10:6379) or 'auto'")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5).close()
    except OSError as err:
        raise BackendError(f"no Ray cluster answers at --address {address}: {err.strerror or err}") from None


# -- chunks: a trial trains and reports every few iterations

def milestones(iterations: int, grace_period: int, reduction_factor: int) -> list[int]:
    """ASHA's rungs below K: grace_period · reduction_factor^k."""
    out, m = [], grace_period
    while m < iterations:
        out.append(m)
        m *= reduction_factor
    return out


def chunk_ends(iterations: int, steps: int, every: int | None = None, rungs=()) -> list[int]:
    """The iterations after which a trial reports (and checkpoints): every ``every`` (default
    :data:`CHECKPOINT_STEPS` learner steps), at each ASHA rung, and at K."""
    every = every or max(1, round(CHECKPOINT_STEPS / steps))
    return sorted({*range(every, iterations, every), *(r for r in rungs if 0 < r < iterations), iterations})


def _done(run_dir: Path) -> int:
    return len(rundir.read_metrics(run_dir)) if (run_dir / rundir.METRICS).is_file() else 0


def trial_runs(spec: dict, params: dict, trial_id: str) -> list[tuple[str, dict]]:
    """A trial's (run name, config): the grid run it names, or the search's seeds at its parameters."""
    if spec["kind"] == "grid":
        return [(params["run"], spec["runs"][params["run"]])]
    prefix = f"{spec['prefix']}{trial_id}"
    decoded = decode(spec["space"], params)
    return [(f"{prefix}-seed{seed}", experiment.trial_config(cfg, decoded, source=prefix))
            for seed, cfg in spec["base"]]


def _trainable(params: dict, spec: dict) -> None:
    """One Tune trial: train its runs chunk by chunk, reporting each chunk with a checkpoint."""
    import ray
    from ray import tune

    trial_id, node = tune.get_context().get_trial_id(), ray.get_runtime_context().get_node_id()
    runs = trial_runs(spec, params, trial_id)
    work = Path(tempfile.gettempdir(), f"ptl-mj-trial-{trial_id}")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    try:
        checkpoint = tune.get_checkpoint()
        if checkpoint is not None:  # restarted after a failure, or the sweep resumed
            checkpoint.to_directory(str(work))
        elif spec.get("resume_from"):  # runs begun in OUT, where this node sees it
            for name, _ in runs:
                src = Path(spec["resume_from"]) / name
                if experiment.begun(src):
                    shutil.copytree(src, work / name)
        first = runs[0][1]
        ends = chunk_ends(first.iterations, configs.steps(first), spec["every"], spec["rungs"])
        for end in ends:
            if min(_done(work / name) for name, _ in runs) >= end:
                continue
            lasts, error = [], None
            for name, cfg in runs:
                out = work / name
                if _done(out) < end:
                    chunk = configs.with_overrides(cfg, {"iterations": end}, source=name)
                    try:
                        train.train(chunk, out, resume=experiment.begun(out), force=out.exists() and
                                    not experiment.begun(out), progress=False)
                    except DIVERGED as err:
                        error = f"{name}: {err}"
                        break
                    why = divergence(out)
                    if why is not None:
                        error = f"{name}: {why}"
                        break
                lasts.append(rundir.read_metrics(out)[-1])
            result = {"iteration": end if error is None else min(_done(work / n) for n, _ in runs), "node": node}
            worst = math.inf if spec["mode"] == "min" else -math.inf  # what a search makes of a diverged trial
            for key in experiment.METRICS:
                result[key] = worst if error else float(np.median([row[key] for row in lasts]))
            if error is not None:
                result["error"] = error
            tune.report(result, checkpoint=tune.Checkpoint.from_directory(str(work)))
            if error is not None:
                return
    finally:
        shutil.rmtree(work, ignore_errors=True)


# -- search spaces as Tune domains; a choice is drawn as an index (Optuna's categories are scalars)

def domains(space: dict) -> dict:
    from ray import tune

    make = {"uniform": lambda a: tune.uniform(*a), "loguniform": lambda a: tune.loguniform(*a),
            "randint": lambda a: tune.randint(a[0], a[1] + 1), "choice": lambda a: tune.choice(list(range(len(a))))}
    return {key: make[kind](args) for key, (kind, args) in space.items()}


def decode(space: dict, params: dict) -> dict:
    """A trial's parameters as config values (choices from their index; numpy scalars as Python's)."""
    out = {}
    for key, (kind, args) in space.items():
        value = params[key]
        value = value.item() if isinstance(value, np.generic) else value
        out[key] = args[value] if kind == "choice" else value
    return out


# -- the driver

class _Namer:
    """Trial names and directories: the run's name, or ``<config>-trial-<trial id>`` (picklable: Tune keeps it)."""

    def __init__(self, prefix: str | None):
        self.prefix = prefix

    def __call__(self, trial) -> str:
        if self.prefix is None:
            return trial.config["run"]
        return f"{self.prefix}{trial.trial_id}"


_SWEEPS: dict[str, "_Sweep"] = {}  # experiment path -> the sweep this process drives


class Forward(TuneCallback):
    """Tune's events to the sweep driving the experiment at ``key``. Tune pickles its callbacks with
    the experiment's state; looking the sweep up by path lets a restored sweep report to the
    process that resumed it."""

    def __init__(self, key: str):
        self.key = key

    def _send(self, event: str, info: dict) -> None:
        sweep = _SWEEPS.get(self.key)
        if sweep is not None:
            getattr(sweep, event)(**info)

    def on_trial_start(self, **info):
        self._send("trial_start", info)

    def on_trial_result(self, **info):
        self._send("trial_result", info)

    def on_trial_recover(self, **info):
        self._send("trial_recover", info)

    def on_trial_complete(self, **info):
        self._send("trial_complete", info)

    def on_trial_error(self, **info):
        self._send("trial_error", info)


class _Sweep:
    """What the driver does with Tune's events: one line per finished trial and an aggregate bar
    (iterations, trials done / running / failed, the best metric, time left); each finished
    trial's runs copied into ``OUT`` at once."""

    def __init__(self, exp: dict, out: Path, prefix: str | None, trials: int, iterations: int, K: int,
                 steps: float, done: dict, progress: bool):
        """``done``: trials finished before (a resumed sweep), name: their iterations."""
        self.exp, self.out, self.namer, self.total, self.K = exp, out, _Namer(prefix), trials, K
        self.search = exp["search"]
        self.metric = self.search["metric"] if self.search else "mean_hand_error_cm"
        self.sign = -1 if self.search and self.search["mode"] == "max" else 1
        self.seeds = len(exp["seeds"]) if self.search else 1
        self.enabled = progress
        self.done_before = sum(done.values())
        self.bar = Progress(iterations, what="iteration", rate_unit="steps", per_item=steps, enabled=progress,
                            start=self.done_before)
        self.start = time.perf_counter()
        self.started: dict[str, float] = {}
        self.iterations: dict[str, int] = {}
        self.finished: set[str] = set(done)  # trial names
        self.failed: dict[str, str] = {}
        self.restarts = 0
        self.best: tuple[float, str] | None = None
        self.first_start: float | None = None  # when the first trial ran: Ray's workers up, code imported

    def say(self, line: str) -> None:
        if self.enabled:
            print(f"\r{line}" if self.bar.tty else line, file=sys.stderr, flush=True)

    def update(self, trials) -> None:
        running = sum(t.status == "RUNNING" and self.namer(t) not in self.finished for t in trials)
        best = f", best {self.metric} {self.best[0]:.4g} ({self.best[1]})" if self.best else ""
        self.bar.update(min(self.done_before + sum(self.iterations.values()), self.bar.total),
                        f"trials {len(self.finished)}/{self.total} done, {running} running, "
                        f"{len(self.failed)} failed{best}")

    def trial_start(self, trial, **info):
        self.started.setdefault(trial.trial_id, time.perf_counter())
        self.first_start = self.first_start or time.perf_counter()

    def trial_result(self, trials, trial, result, **info):
        self.iterations[trial.trial_id] = int(result.get("iteration", 0)) * self.seeds
        value = result.get(self.metric)
        if "error" not in result and value is not None and math.isfinite(value) and (
                self.best is None or self.sign * value < self.sign * self.best[0]):
            self.best = (value, self.namer(trial))
        self.update(trials)

    def trial_recover(self, trial, **info):
        self.restarts += 1
        self.say(f"{self.namer(trial)}: its worker failed; restarting it from its last checkpoint "
                 f"(restart {trial.num_failures} of {MAX_FAILURES})")

    def trial_complete(self, trials, trial, **info):
        self.finish(trials, trial)

    def trial_error(self, trials, trial, **info):
        self.finish(trials, trial, f"failed {MAX_FAILURES + 1} times ({_last_line(trial.error_file)})")

    def finish(self, trials, trial, error: str | None = None) -> None:
        name = self.namer(trial)
        runs = copy_runs(trial.checkpoint, self.out) if trial.checkpoint is not None else []
        result = trial.last_result or {}
        error = error or result.get("error")
        self.finished.add(name)
        wall = time.perf_counter() - self.started.get(trial.trial_id, self.start)
        head = f"[{len(self.finished)}/{self.total}]"
        tail = f"({wall:.0f} s; {time.perf_counter() - self.start:.0f} s in all)"
        if error:
            self.failed[name] = error
            self.say(f"{head} {name}: {error} {tail}")
        elif self.search:
            params = ", ".join(f"{k.rsplit('.', 1)[-1]}={_short(v)}"
                               for k, v in decode(self.search["space"], trial.config).items())
            at = int(result.get("iteration", 0))
            stopped = f", stopped early at iteration {at}" if at < self.K else ""
            self.say(f"{head} {name} ({params}): {self.metric} {result.get(self.metric, math.nan):.4g}, "
                     f"median of {self.seeds} seed(s){stopped} {tail}")
        elif runs:
            self.say(f"{head} {experiment.run_line(runs[0], rundir.read_metrics(self.out / runs[0])[-1])} {tail}")
        self.update(trials)


def _short(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _last_line(path) -> str:
    try:
        lines = [line for line in Path(path).read_text().splitlines() if line.strip()]
        return lines[-1][:200] if lines else "no error file"
    except (OSError, TypeError):
        return "see ray.log"


def copy_runs(checkpoint, out: Path) -> list[str]:
    """Copy each run directory of a trial's checkpoint into ``out``: a copy beside the target,
    renamed over it, so ``OUT/<run>`` is the old run or the new one, never a mix."""
    names = []
    with checkpoint.as_directory() as src:
        for run in sorted(p for p in Path(src).iterdir() if p.is_dir()):
            tmp, old, target = out / f"{TEMP_PREFIX}{run.name}", out / f"{TEMP_PREFIX}old-{run.name}", out / run.name
            for stale in (tmp, old):
                shutil.rmtree(stale, ignore_errors=True)
            shutil.copytree(run, tmp)
            if target.exists():
                os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
            names.append(run.name)
    return names


@contextlib.contextmanager
def _ray_logs(path: Path, names=("ray",)):
    """The Python log records of Ray, Ray Tune (and Optuna) into ``path`` while the sweep runs, not onto
    the terminal. Entered after ``ray.init(configure_logging=False)``, which empties Ray's logger."""
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    if "optuna" in names:
        import optuna

        optuna.logging.disable_default_handler()  # its own stderr handler, made on first use
    saved = []
    for name in names:
        logger = logging.getLogger(name)
        saved.append((logger, logger.handlers[:], logger.propagate, logger.level))
        logger.handlers, logger.propagate = [handler], False
        logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        for logger, handlers, propagate, level in saved:
            logger.handlers, logger.propagate = handlers, propagate
            logger.setLevel(level)
        handler.close()


def storage_location(out: Path, storage: str | None) -> tuple[str, str]:
    """(storage_path, experiment name): ``OUT/tune`` by default, else ``STORAGE/<OUT's name>``."""
    if storage is None:
        return str(out), TUNE_DIR
    if "://" not in storage:
        storage = str(Path(storage).resolve())
    return storage, out.name


def _join(storage_path: str, name: str) -> str:
    return f"{storage_path.rstrip('/')}/{name}"


def _delete(path: str) -> None:
    if "://" in path:
        import pyarrow.fs

        fs, where = pyarrow.fs.FileSystem.from_uri(path)
        with contextlib.suppress(FileNotFoundError):
            fs.delete_dir(where)
    else:
        shutil.rmtree(path, ignore_errors=True)


def prepare(exp: dict, out, overrides=None, resume=False, force=False, address=None, storage=None) -> dict:
    """Every check before Ray starts: the experiment, every run's config, the run directories and
    Tune's state, Ray (and Optuna) installed, a cluster at ``address``. Returns the plan."""
    out = Path(out).resolve()
    search = exp["search"]
    p = {"exp": exp, "out": out, "search": search, "resume": resume, "force": force, "address": address,
         "base": None, "plan": [], "todo": [], "prefix": None, "rungs": []}
    if search:
        base = experiment.search_base(exp, overrides)
        K = base[0][1].iterations
        grace = search["grace_period"] or max(1, K // 10)
        if search["scheduler"] == "asha":
            if grace > K:
                raise configs.ConfigError(f"{exp['path']}: experiment.search.grace_period = {grace} exceeds K = {K}")
            p["rungs"] = milestones(K, grace, search["reduction_factor"])
        prefix = experiment.trial_prefix(exp)
        begun = sorted(q.name for q in out.glob(f"{prefix}*-seed*")) if out.is_dir() else []
        if begun and not (resume or force):
            raise rundir.RunError(f"{out} already holds runs of a search ({begun[0]}, ...); pass --resume to "
                                  "continue it or --force to start it over")
        done = {n.rsplit("-seed", 1)[0] for n in begun} if resume else set()  # copied into OUT: finished
        p.update(base=base, K=K, grace=grace, prefix=prefix, begun=begun, trials=search["budget"],
                 iterations=search["budget"] * K * len(base), steps=configs.steps(base[0][1]),
                 done={n: K * len(base) for n in done})
    else:
        plan = experiment.runs(exp, overrides)
        for directory, cfg in plan:
            train.prepare_run(out / directory, cfg, resume=resume and experiment.begun(out / directory),
                              force=force, dry_run=True)
        todo = [d for d, cfg in plan if not (resume and _done(out / d) >= cfg.iterations)]
        K = {d: cfg.iterations for d, cfg in plan}
        p.update(plan=plan, todo=todo, K=max(K.values()), trials=len(plan), iterations=sum(K.values()),
                 steps=float(np.mean([configs.steps(cfg) for _, cfg in plan])),
                 done={d: K[d] for d in K if d not in todo})
    require_ray(search["algorithm"] if search else None)
    from ray import tune

    p["storage_path"], p["name"] = storage_location(out, storage)
    p["where"] = _join(p["storage_path"], p["name"])
    p["restorable"] = tune.Tuner.can_restore(p["where"])
    if p["restorable"] and not (resume or force):
        raise rundir.RunError(f"{p['where']} holds an earlier sweep; pass --resume to continue it or --force to "
                              "start over")
    if resume and search and not p["restorable"]:
        raise rundir.RunError(f"nothing to resume: no Ray Tune state at {p['where']}")
    check_address(address)
    return p


def run(exp: dict, out, overrides=None, resume=False, force=False, address=None, cpus=None, storage=None,
        progress=True) -> dict:
    """Run the experiment on Ray Tune (a local Ray with ``cpus`` CPUs, default ``threads``, or the
    cluster at ``address``); returns its summary, also written as ``OUT/summary.json``. Nothing
    starts unless :func:`prepare` passes. A Ray started here is shut down before returning."""
    p = prepare(exp, out, overrides, resume, force, address, storage)
    if not p["search"] and not p["todo"]:  # --resume, and every run is complete: nothing for Ray to do
        return _summary(p, None, _Sweep(exp, p["out"], None, 0, 0, 0, 1, {}, False), time.perf_counter(), 0)
    import ray

    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # Tune's classic reporter, silent at verbose=0
    os.environ.setdefault("TUNE_DISABLE_SIGINT_HANDLER", "1")  # Ctrl-C stops the driver (exit 130): --resume
    os.environ.setdefault("TUNE_GLOBAL_CHECKPOINT_S", "2")  # the experiment's state saved often (it is small)
    os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")
    out = p["out"]
    start = time.perf_counter()
    started = not ray.is_initialized()
    if started:
        try:
            if p["address"] is None:
                ray.init(num_cpus=cpus or p["exp"]["threads"], include_dashboard=False, log_to_driver=False,
                         configure_logging=False, object_store_memory=256 * 2**20)
            else:
                ray.init(address=p["address"], log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as err:
            where = f" at --address {p['address']}" if p["address"] else ""
            raise BackendError(f"cannot start Ray{where}: {str(err).splitlines()[0]}") from None
    try:
        out.mkdir(parents=True, exist_ok=True)
        optuna = p["search"] and p["search"]["algorithm"] == "optuna"
        with _ray_logs(out / LOG, ("ray", "optuna") if optuna else ("ray",)):
            logging.getLogger("ray").info("ptl_mj: Ray's session logs are under each node's Ray temporary "
                                          "directory (RAY_TMPDIR, default /tmp/ray), session_latest/logs")
            return _fit(p, progress, start)
    finally:
        _SWEEPS.pop(p["where"], None)
        if started:
            ray.shutdown()


def _fit(p: dict, progress: bool, start: float) -> dict:
    import ray
    from ray import tune

    exp, out, search = p["exp"], p["out"], p["search"]
    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < 1:
        raise BackendError("the Ray cluster has no CPUs to run trials on")
    sweep = _Sweep(exp, out, p["prefix"], p["trials"], p["iterations"], p["K"], p["steps"], p["done"], progress)
    spec = {"kind": "search" if search else "grid", "mode": search["mode"] if search else "min",
            "every": exp["checkpoint_every"], "rungs": p["rungs"], "resume_from": str(out) if p["resume"] else None}
    if search:
        spec.update(base=p["base"], space=search["space"], prefix=p["prefix"])
    else:
        spec["runs"] = dict(p["plan"])
    _SWEEPS[p["where"]] = sweep
    trainable = tune.with_parameters(_trainable, spec=spec)
    if p["resume"] and p["restorable"]:
        tuner = tune.Tuner.restore(p["where"], trainable, resume_unfinished=True, resume_errored=True)
    else:
        if p["force"]:
            if p["restorable"]:
                _delete(p["where"])
            for name in p.get("begun", []):
                shutil.rmtree(out / name, ignore_errors=True)
        namer = _Namer(p["prefix"])
        run_config = tune.RunConfig(
            name=p["name"], storage_path=p["storage_path"], verbose=0, log_to_file=True,
            callbacks=[Forward(p["where"])], failure_config=tune.FailureConfig(max_failures=MAX_FAILURES),
            checkpoint_config=tune.CheckpointConfig(num_to_keep=1))
        if search:
            tune_config = tune.TuneConfig(
                metric=search["metric"], mode=search["mode"], num_samples=search["budget"],
                search_alg=_searcher(search), scheduler=_scheduler(search, p["K"], p["grace"]),
                max_concurrent_trials=search["max_concurrent"], reuse_actors=True,
                trial_name_creator=namer, trial_dirname_creator=namer)
            space = domains(search["space"])
        else:
            tune_config = tune.TuneConfig(reuse_actors=True, trial_name_creator=namer, trial_dirname_creator=namer)
            space = {"run": tune.grid_search(p["todo"])}
        tuner = tune.Tuner(trainable, param_space=space, tune_config=tune_config, run_config=run_config)
    results = tuner.fit()
    sweep.bar.close()
    return _summary(p, results, sweep, start, cpus)


def _searcher(search):
    if search["algorithm"] == "optuna":
        from ray.tune.search.optuna import OptunaSearch

        return OptunaSearch(seed=search["seed"])
    from ray.tune.search import BasicVariantGenerator

    return BasicVariantGenerator(random_state=search["seed"])


def _scheduler(search, K, grace):
    if search["scheduler"] != "asha":
        return None
    from ray.tune.schedulers import ASHAScheduler

    return ASHAScheduler(time_attr="iteration", max_t=K, grace_period=grace,
                         reduction_factor=search["reduction_factor"])


def _summary(p: dict, results, sweep: _Sweep, start: float, cpus: int) -> dict:
    """Copy every trial's runs (the callbacks did so as they finished; again is harmless), name the
    failures, and write ``OUT/summary.json`` (:func:`ptl_mj.learn.experiment.summarise`)."""
    exp, out, search = p["exp"], p["out"], p["search"]
    failed, trials = dict(sweep.failed), []
    for result in results or []:
        name = Path(result.path).name
        if result.checkpoint is not None:
            copy_runs(result.checkpoint, out)
        metrics = result.metrics or {}
        error = metrics.get("error") or (_last_line_of(result.error) if result.error else None)
        if error:
            failed.setdefault(name, error)
        trials.append({"trial": name, "config": result.config, "metrics": metrics, "error": error})
    if not search:
        if failed:
            raise rundir.RunError(f"{len(failed)} of {len(p['plan'])} runs failed on Ray: "
                                  + "; ".join(f"{k}: {v}" for k, v in sorted(failed.items()))
                                  + f". The others are in {out}; --resume continues the sweep")
        summary = experiment.summarise(out, [d for d, _ in p["plan"]], params=experiment.plan_params(exp))
    else:
        metric, entries, names = search["metric"], [], []
        for t in sorted(trials, key=lambda t: t["trial"]):
            names += sorted(q.name for q in out.glob(f"{t['trial']}-seed*") if (q / rundir.METRICS).is_file())
            entries.append({"trial": t["trial"], "params": decode(search["space"], t["config"]),
                            metric: t["metrics"].get(metric), "iteration": t["metrics"].get("iteration"),
                            "error": t["error"]})
        ok = [e for e in entries if not e["error"] and e[metric] is not None and math.isfinite(e[metric])]
        summary = experiment.summarise(out, names) if names else {"methods": {}}
        for e in entries:
            if e["trial"] in summary["methods"]:
                summary["methods"][e["trial"]]["params"] = e["params"]
        best = (min if search["mode"] == "min" else max)(ok, key=lambda e: e[metric]) if ok else None
        summary["search"] = {key: search[key] for key in ("metric", "mode", "budget", "algorithm", "scheduler")}
        summary["search"].update(best=best, trials=entries)
    summary["nodes"] = {t["trial"]: t["metrics"].get("node") for t in trials}  # the Ray node that ran each trial
    summary.update(backend="ray", wall_s=round(time.perf_counter() - start, 1), cpus=cpus, restarts=sweep.restarts,
                   first_trial_s=round(sweep.first_start - start, 2) if sweep.first_start else None)
    write_json(out / "summary.json", summary)
    return summary


def _last_line_of(error) -> str:
    lines = [line for line in str(error).splitlines() if line.strip()]
    return f"{type(error).__name__}: {lines[-1][:200] if lines else ''}"
