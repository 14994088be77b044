"""Stable-Baselines3 PPO, SAC and DQN on the reaches, written as ``ptl_mj.train`` writes runs.

The run directory (:mod:`ptl_mj.rundir`'s files where they exist):

======================  =======================================================================
file                    contents
======================  =======================================================================
``config.toml``         the resolved config (:mod:`ptl_mj.baselines.config`)
``provenance.json``     versions, commit and CPU of the process that trained it (and of resumes)
``metrics.csv``         one row per training episode (env 0's, then env 1's… in the order they
                        end), columns :data:`ptl_mj.rundir.COLUMNS`; ``iteration`` counts episodes
``policy.pt``           the checkpoint: the policy's (and value / Q networks') weights and
                        optimiser states, the observation normaliser's statistics, agent steps
                        done, metrics rows, each env's phase d (``torch.load(weights_only=True)``)
``replay_buffer.npz``   SAC's or DQN's replay buffer as plain arrays (for resuming)
``trajectory.npz``      one deterministic evaluation episode after training (``figures``, ``render``)
``evaluation.json``     that episode's metrics, samples and wall time
``evaluation_d1.json``  (:func:`reevaluate`) the trained policy's episode at another phase, here
                        d = 1: a phased run's policy on the precise trajectory
======================  =======================================================================

A checkpoint (the replay buffer, then ``policy.pt``, whose rename is the commit) is written after every
``checkpoint_every`` training episodes and at the end: by default after every episode for PPO and
every :data:`ptl_mj.baselines.config.OFF_POLICY_CHECKPOINT_EVERY` for SAC and DQN, whose checkpoint writes the whole
replay buffer (hundreds of MB at millions of samples). Nothing in a run directory is unpickled:
``policy.pt`` holds only tensors, numbers and strings and is read with
``torch.load(weights_only=True)`` into an agent rebuilt from the run's own ``config.toml``, the
buffer with ``numpy.load(allow_pickle=False)``; the pickles of an earlier version (``model.zip``,
``vecnormalize.pkl``, ``replay_buffer.pkl``) are never read. ``resume`` continues from the
checkpoint: the weights, the optimisers, the normaliser, the replay buffer and the phases come back;
the episode that was running is restarted, PPO's partly filled rollout is collected again, and the
random streams restart from a seed derived from the step count, so a resumed run is reproducible
(SAC's buffer, written first, may hold up to ``checkpoint_every`` episodes more than the checkpoint
after an interruption; they are kept) but not bit-identical to an
uninterrupted one. A run with the same config and seed is bit-identical (except ``wall_s``).
"""

from __future__ import annotations

import functools
import math
import pickle
import re
import time
import zipfile
from pathlib import Path

import gymnasium
import numpy as np

from ptl_mj import libraries, provenance, rundir
from ptl_mj.baselines import config as configs
from ptl_mj.files import OutputError, atomic_write, read_text, write_json
from ptl_mj.gym import ReachEnv
from ptl_mj.gym.increments import ExcitationIncrements, VecExcitationIncrements
from ptl_mj.learn import config as learn_config
from ptl_mj.physics.actuation import MuscleStateError
from ptl_mj.progress import Progress
from ptl_mj.rundir import COLUMNS, CONFIG, METRICS, TRAJECTORY, RunError
from ptl_mj.suite.rollout import episode_trajectory

CHECKPOINT, BUFFER, EVALUATION = "policy.pt", "replay_buffer.npz", "evaluation.json"
LEGACY = ("model.zip", "vecnormalize.pkl", "replay_buffer.pkl", "state.json")  # an earlier version's; never read
FORMAT = "ptl_mj.baselines checkpoint 2"
CHECKPOINT_KEYS = {"format", "algo", "timesteps", "n_updates", "params", "variables", "normalizer", "rows", "d",
                   "wall_s"}
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
_OUTPUTS = (METRICS, CHECKPOINT, BUFFER, TRAJECTORY, EVALUATION, rundir.PROVENANCE, *LEGACY)


class ActionRepeat(gymnasium.Wrapper):
    """Hold each action for ``k`` environment steps (fewer, at the episode's end); the reward is
    their sum, the observation and info the last step's."""

    def __init__(self, env, k: int):
        super().__init__(env)
        self.k = int(k)

    def step(self, action):
        total = 0.0
        for _ in range(self.k):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += reward
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


def _reach_env(cfg: configs.BaselineConfig) -> ReachEnv:
    b = cfg.baselines
    return ReachEnv(task=cfg.task_name, model=cfg.model, reward=b["reward"],
                    symmetric_actions=b["symmetric_actions"], **configs.task_kwargs(cfg))


def check_task(cfg: configs.BaselineConfig, source: str) -> None:
    """Build the task once, so that a keyword it rejects is a :class:`~ptl_mj.baselines.config.ConfigError`."""
    from ptl_mj.suite.ptl_arm import TaskArgumentError

    try:
        _reach_env(cfg).close()
    except TaskArgumentError as err:
        table = "baselines" if err.keyword in ("reward", "symmetric_actions") else "task"
        reason = str(err).removeprefix(f"{', '.join(err.keywords)}: ").removeprefix(f"{err.keyword}: ")
        raise configs.ConfigError(f"{source}: {table}.{err.keyword}: {reason}") from None
    except (TypeError, ValueError, ArithmeticError) as err:
        raise configs.ConfigError(f"{source}: {err}") from None


def make_env(cfg: configs.BaselineConfig) -> gymnasium.Env:
    """The training environment of ``cfg`` (with :class:`ActionRepeat` when ``action_repeat`` > 1,
    and DQN's discrete excitation increments, :class:`ptl_mj.gym.increments.ExcitationIncrements`)."""
    b = cfg.baselines
    env, k = _reach_env(cfg), b["action_repeat"]
    env = ActionRepeat(env, k) if k > 1 else env
    return ExcitationIncrements(env, b["increment"]) if b["algo"] == "dqn" else env


def _worker_env(cfg: configs.BaselineConfig) -> gymnasium.Env:
    """:func:`make_env` in a ``SubprocVecEnv`` worker, which leaves Ctrl-C to the main process
    (that closes the workers; they would otherwise each print a traceback)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return make_env(cfg)


def learning_rate(b: dict):
    """SB3's ``learning_rate`` for the ``[baselines]`` table ``b``: the number, or for
    ``lr_schedule = "linear"`` SB3's linear schedule from it to 0 over the whole budget (SB3 passes
    the fraction left, which a resumed or ``--stop-at`` run keeps counting against the budget)."""
    if b["lr_schedule"] == "linear":
        from stable_baselines3.common.utils import LinearSchedule

        return LinearSchedule(b["learning_rate"], 0.0, 1.0)
    return b["learning_rate"]


def agent(cfg: configs.BaselineConfig, env, seed: int, evaluation: bool = False):
    """A fresh SB3 agent of ``cfg`` on ``env`` (``evaluation``: a one-transition replay buffer, for
    loading weights into). SB3's own refusals become a :class:`~ptl_mj.baselines.config.ConfigError`."""
    from stable_baselines3 import DQN, PPO, SAC

    b = cfg.baselines
    common = {"learning_rate": learning_rate(b), "gamma": b["gamma"], "seed": seed % configs.SEED_LIMIT,
              "device": "cpu", "verbose": 0}
    try:
        if b["algo"] == "ppo":
            return PPO("MlpPolicy", env, n_steps=b["n_steps"], batch_size=b["batch_size"], n_epochs=b["n_epochs"],
                       gae_lambda=b["gae_lambda"], clip_range=b["clip_range"], ent_coef=b["ent_coef"],
                       policy_kwargs={"net_arch": list(b["net"]), "log_std_init": b["log_std_init"]}, **common)
        agent_steps = cfg.steps // b["action_repeat"]
        if b["algo"] == "dqn":
            return DQN("MlpPolicy", env, buffer_size=1 if evaluation else min(b["buffer_size"], agent_steps),
                       learning_starts=b["learning_starts"], batch_size=b["batch_size"], tau=b["tau"],
                       train_freq=b["train_freq"], gradient_steps=b["gradient_steps"],
                       target_update_interval=b["target_update_interval"],
                       exploration_fraction=b["exploration_fraction"],
                       exploration_initial_eps=b["exploration_initial_eps"],
                       exploration_final_eps=b["exploration_final_eps"], max_grad_norm=b["max_grad_norm"],
                       policy_kwargs={"net_arch": list(b["net"])}, **common)
        return SAC("MlpPolicy", env, buffer_size=1 if evaluation else min(b["buffer_size"], agent_steps),
                   batch_size=b["batch_size"], learning_starts=b["learning_starts"], tau=b["tau"],
                   train_freq=b["train_freq"], gradient_steps=b["gradient_steps"], ent_coef=b["ent_coef"],
                   policy_kwargs={"net_arch": list(b["net"])}, **common)
    except (ValueError, AssertionError, TypeError) as err:
        raise configs.ConfigError(f"[baselines]: Stable-Baselines3 refuses these settings: {err}") from None
    except RuntimeError as err:
        if "alloc" in str(err):
            raise MemoryError(f"the networks of baselines.net = {b['net']} do not fit ({err})") from None
        raise


def vec_env(cfg: configs.BaselineConfig, subproc: bool = False):
    """The ``envs`` training envs: batched (:class:`ptl_mj.gym.sb3.ReachSB3VecEnv`, every arm in one
    compiled call, bit for bit SB3's ``DummyVecEnv`` over :func:`make_env`), or in worker processes."""
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    from ptl_mj.gym.sb3 import ReachSB3VecEnv

    b = cfg.baselines
    if subproc:
        vec = SubprocVecEnv([functools.partial(_worker_env, cfg)] * b["envs"], start_method="forkserver")
    else:
        vec = ReachSB3VecEnv(cfg.task_name, b["envs"], model=cfg.model, reward=b["reward"],
                             symmetric_actions=b["symmetric_actions"], action_repeat=b["action_repeat"],
                             stagger=b["stagger"], **configs.task_kwargs(cfg))
        if b["algo"] == "dqn":
            vec = VecExcitationIncrements(vec, b["increment"], vec.get_attr("observation_slices", [0])[0]["excitation"])
    if not (b["normalize_obs"] or b["normalize_reward"]):
        return vec
    return VecNormalize(vec, norm_obs=b["normalize_obs"], norm_reward=b["normalize_reward"], gamma=b["gamma"])


# -- the checkpoint: plain tensors, numbers and strings only

def _tensor(array):
    import torch

    return torch.from_numpy(np.array(array, dtype=np.float64, copy=True))


def save_checkpoint(path, model, vec, rows, d, wall_s: float) -> Path:
    """``policy.pt``: everything resuming needs but SAC's buffer, atomically (its rename commits)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    normalizer = None
    if isinstance(vec, VecNormalize):
        normalizer = {f"{which}_{key}": _tensor(getattr(getattr(vec, f"{which}_rms"), key))
                      for which in ("obs", "ret") for key in ("mean", "var", "count")}
    variables = {name: getattr(model, name).detach().clone() for name in libraries.sb3_saved_tensors(model)}
    state = {"format": FORMAT, "algo": model.__class__.__name__.lower(), "timesteps": int(model.num_timesteps),
             **libraries.sb3_counters(model),
             "params": model.get_parameters(),
             "variables": variables, "normalizer": normalizer, "rows": [dict(r) for r in rows],
             "d": [int(x) for x in d], "wall_s": float(wall_s)}
    return atomic_write(path, write=lambda f: torch.save(state, f))


def _refused(path, err) -> RunError:
    found = re.search(r"GLOBAL ([\w.]+)", str(err))
    what = f"a {found.group(1)} object" if found else "objects of other kinds"
    return RunError(f"refusing to load {path}: it holds {what}, and only tensors, numbers and strings are "
                    "loaded (loading other objects could run code)")


def load_checkpoint(path) -> dict:
    """``policy.pt`` read with ``torch.load(weights_only=True)``: nothing in it is executed. A file
    holding other objects, unreadable or not a baseline checkpoint is a :class:`RunError` naming it."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise RunError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        raise _refused(path, err) from None
    except Exception as err:
        raise RunError(f"checkpoint {path} is corrupt or unreadable ({type(err).__name__}: {err})") from None
    if not isinstance(state, dict) or not CHECKPOINT_KEYS <= set(state) or state["format"] != FORMAT:
        raise RunError(f"{path} is not a ptl_mj.baselines checkpoint")
    try:
        state["timesteps"], state["d"] = int(state["timesteps"]), [int(x) for x in state["d"]]
        state["rows"] = [{c: int(r[c]) if c in rundir.INTEGER_COLUMNS else float(r[c]) for c in COLUMNS}
                         for r in state["rows"]]
    except (KeyError, TypeError, ValueError) as err:
        raise RunError(f"checkpoint {path} is corrupt ({type(err).__name__}: {err})") from None
    return state


def restore(model, vec, state: dict, path) -> None:
    """Put a checkpoint's weights, optimiser states and normaliser statistics into ``model`` and
    ``vec``, which were built from the run's config; a mismatch is a :class:`RunError` naming ``path``."""
    from stable_baselines3.common.vec_env import VecNormalize

    try:
        if state["algo"] != model.__class__.__name__.lower():
            raise ValueError(f"it holds a {state['algo']} agent")
        model.set_parameters(state["params"], exact_match=True, device="cpu")
        for name, value in state["variables"].items():
            target = getattr(model, name)
            if target.shape != value.shape:
                raise ValueError(f"{name} has shape {tuple(value.shape)}, not {tuple(target.shape)}")
            target.data.copy_(value)
        if isinstance(vec, VecNormalize):
            saved = state["normalizer"]
            if saved is None:
                raise ValueError("it holds no normaliser statistics, and the config normalises")
            for which in ("obs", "ret"):
                rms = getattr(vec, f"{which}_rms")
                for key in ("mean", "var"):
                    value = saved[f"{which}_{key}"].numpy()
                    if value.shape != np.shape(getattr(rms, key)) or not np.isfinite(value).all():
                        raise ValueError(f"its normaliser's {which}_{key} has the wrong shape or is not finite")
                    setattr(rms, key, value.copy())
                rms.count = float(saved[f"{which}_count"])
    except (ValueError, RuntimeError, KeyError, TypeError, AttributeError) as err:
        raise RunError(f"{path} does not match the run's config.toml ({err})") from None
    model.num_timesteps = state["timesteps"]
    # DQN's target network's update count: checkpoints before it was saved hold none (0)
    libraries.set_sb3_counters(model, state["n_updates"], state.get("n_calls", 0))


def save_buffer(path, model) -> Path:
    """SAC's replay buffer as plain arrays (``numpy.load(allow_pickle=False)`` reads them)."""
    buf = model.replay_buffer
    arrays = {k: getattr(buf, k) for k in _BUFFER_ARRAYS}
    return atomic_write(path, write=lambda f: np.savez(f, pos=np.int64(buf.pos), full=np.bool_(buf.full),
                                                        timesteps=np.int64(model.num_timesteps), **arrays))


def load_buffer(path, model) -> None:
    """Fill ``model``'s replay buffer from :func:`save_buffer`'s file, oldest transitions first
    (a larger buffer, of a run resumed to a larger budget, keeps them all)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            saved = {k: data[k] for k in (*_BUFFER_ARRAYS, "pos", "full")}
    except ValueError as err:
        if "allow_pickle" in str(err) or "Object arrays" in str(err):
            raise RunError(f"refusing to load {path}: it holds objects, and only arrays of numbers are "
                           "loaded (loading objects could run code)") from None
        raise RunError(f"replay buffer {path} is corrupt or unreadable ({err})") from None
    except (KeyError, OSError, EOFError, zipfile.BadZipFile) as err:
        raise RunError(f"replay buffer {path} is corrupt or unreadable ({type(err).__name__}: {err})") from None
    buf = model.replay_buffer
    try:
        pos, full = int(saved["pos"]), bool(saved["full"])
        n = len(saved["observations"]) if full else pos
        for key in _BUFFER_ARRAYS:
            old, new = saved[key], getattr(buf, key)
            if old.dtype.kind not in "biuf" or old.shape[1:] != new.shape[1:]:
                raise ValueError(f"{key} has shape {old.shape}")
            ordered = np.roll(old, -pos, axis=0)[:n] if full else old[:n]
            kept = ordered[-len(new):]
            new[:len(kept)] = kept
        k = min(n, buf.buffer_size)
        buf.full, buf.pos = k == buf.buffer_size, k % buf.buffer_size
    except (ValueError, IndexError, TypeError) as err:
        raise RunError(f"replay buffer {path} does not match the run's config.toml ({err})") from None


# -- the run directory

def derived(out) -> list[Path]:
    """The files that describe a run's result (``evaluation.json``, ``evaluation_d*.json``): removed
    or redone whenever the run changes."""
    return sorted(p for p in Path(out).glob("evaluation*.json") if p.is_file())


def _legacy_error(out: Path) -> RunError | None:
    found = [name for name in LEGACY if (out / name).exists()]
    if not found:
        return None
    return RunError(f"{out} holds an earlier version's run ({', '.join(found)}: pickles, which are never "
                    f"loaded since they could run code) and no {CHECKPOINT}; train it anew with --force")


def prepare_run(out: Path, cfg: configs.BaselineConfig, resume: bool, force: bool) -> dict | None:
    """Check the run directory before any work, changing nothing; returns the checkpoint to
    resume from (:func:`load_checkpoint`), if any."""
    rundir.check_out(out, resume, force)
    state = None
    if resume:
        if not (out / CONFIG).is_file():
            raise RunError(f"nothing to resume: {out} holds no {CONFIG}")
        saved = configs.loads(read_text(out / CONFIG), str(out / CONFIG))
        rundir.check_same_run(out, saved, cfg, budget="steps")
        if (out / CHECKPOINT).is_file():
            state = load_checkpoint(out / CHECKPOINT)
            done = state["timesteps"] * cfg.baselines["action_repeat"]
            if cfg.steps < done:
                raise RunError(f"cannot resume {out} with --steps {cfg.steps:,}: {done:,} samples are already "
                               "done (give at least that many, or --force to train anew)")
            if cfg.baselines["algo"] in configs.OFF_POLICY and not (out / BUFFER).is_file():
                raise RunError(f"cannot resume {out}: {out / BUFFER} (the replay buffer) is missing")
        else:
            legacy = _legacy_error(out)
            if legacy is not None:
                raise legacy
            if (out / METRICS).is_file() and rundir.read_metrics(out / METRICS):
                raise RunError(f"cannot resume {out}: {out / METRICS} holds results but there is no "
                               f"{CHECKPOINT}; use --force to train it anew")
    elif not force:
        rundir.refuse_overwrite(out)
    return state


def _clear(out: Path, force: bool) -> None:
    """What the run is about to change: with ``force`` every file of a run, else the derived ones."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        for path in derived(out):
            path.unlink()
        if force:
            for name in _OUTPUTS:
                (out / name).unlink(missing_ok=True)
    except OSError as err:
        raise OutputError(f"cannot write to --out {out}: {err.strerror or err}") from None


class _Recorder:
    """SB3 callback: a metrics row per finished training episode, checkpoints, the progress line."""

    def __init__(self, run, rows, every, bar):
        from stable_baselines3.common.callbacks import BaseCallback

        recorder = self

        class Callback(BaseCallback):
            def _on_step(self) -> bool:
                return recorder.on_step(self.locals["infos"], self.model)

        self.callback = Callback()
        self.run, self.rows, self.every, self.bar = run, rows, every, bar
        self.since, self.t0 = 0, time.perf_counter()
        self.stop: int | None = None  # agent steps after which training pauses (train's stop_at)

    def on_step(self, infos, model) -> bool:
        ended = False
        for info in infos:
            metrics = info.get("episode_metrics")
            if metrics is None:
                continue
            now = time.perf_counter()
            row = {"iteration": len(self.rows) + 1, **{c: metrics[c] for c in COLUMNS[1:-1]},
                   "wall_s": round(now - self.t0, 3)}
            if not math.isfinite(row["actual_error"]):
                raise FloatingPointError(f"episode {row['iteration']}: the arm's state turned non-finite")
            self.t0 = now
            self.rows.append(row)
            self.since, ended = self.since + 1, True
            if self.since >= self.every:
                self.run.checkpoint(model, self.rows)
                self.since = 0
        if self.stop is not None and model.num_timesteps >= self.stop:
            return False
        if not ended and model.num_timesteps % 1000:
            return True
        samples = model.num_timesteps * self.run.repeat
        last = self.rows[-1] if self.rows else None
        self.bar.update(min(samples, self.run.cfg.steps),
                        f"episodes={len(self.rows)}" + (f"  d={last['d']}  err={last['mean_hand_error_cm']:.2f} cm"
                                                        if last else ""))
        return True


class _Run:
    def __init__(self, cfg, out, vec):
        self.cfg, self.out, self.vec = cfg, out, vec
        self.repeat = cfg.baselines["action_repeat"]
        self.wall, self.t_start = 0.0, time.perf_counter()

    def phases(self) -> list[int]:
        return [int(d) for d in self.vec.get_attr("d")]

    def checkpoint(self, model, rows) -> None:
        """SAC's buffer, then ``policy.pt`` (the commit), then ``metrics.csv`` (a copy of its rows);
        a network whose weights are no longer finite is never saved: the run diverged."""
        _check_finite(model, len(rows))
        if self.cfg.baselines["algo"] in configs.OFF_POLICY:
            save_buffer(self.out / BUFFER, model)
        save_checkpoint(self.out / CHECKPOINT, model, self.vec, rows, self.phases(),
                        round(self.wall + time.perf_counter() - self.t_start, 3))
        rundir.write_metrics(self.out / METRICS, rows)


def _check_finite(model, episodes: int) -> None:
    import torch

    for name, value in model.policy.state_dict().items():
        if value.is_floating_point() and not torch.isfinite(value).all():
            raise FloatingPointError(f"the agent diverged after {episodes} episode(s): its weights {name} are not "
                                     "finite (try a smaller learning_rate)")


def _diverged(err: ValueError, episodes: int) -> FloatingPointError:
    """SB3's refusal of a non-finite network output (a distribution's NaN parameters) as a divergence."""
    return FloatingPointError(f"the agent diverged after {episodes} episode(s): its network's outputs are not "
                              f"finite (try a smaller learning_rate): {str(err).splitlines()[0].rstrip(':')}")


def train(cfg: configs.BaselineConfig, out, resume: bool = False, force: bool = False, progress: bool = True,
          checkpoint_every: int | None = None, subproc: bool = False, stop_at: int | None = None) -> dict:
    """Train ``cfg`` in ``out`` (or continue it); returns the evaluation episode's metrics.

    ``checkpoint_every``: training episodes between checkpoints (None: 1 for PPO,
    :data:`ptl_mj.baselines.config.OFF_POLICY_CHECKPOINT_EVERY` for SAC and DQN).

    ``out`` is locked while it runs (:class:`ptl_mj.rundir.RunLock`): a second writer fails at once.
    A directory this call created is removed again if the run is refused before it starts.
    ``subproc`` steps the ``envs`` environments in worker processes (SB3's ``SubprocVecEnv``)
    instead of in this one (``DummyVecEnv``); the results are the same either way. ``stop_at``
    pauses training after that many samples of the budget (a checkpoint and an evaluation, as at
    the end; ``resume`` continues with the budget's schedules: what a search's early stopping needs)."""
    out = Path(out)
    if checkpoint_every is None:
        checkpoint_every = configs.OFF_POLICY_CHECKPOINT_EVERY if cfg.baselines["algo"] in configs.OFF_POLICY else 1
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} exists and is not a directory")
    created = not out.exists()
    started = []
    try:
        with rundir.RunLock(out):
            return _train(cfg, out, resume, force, progress, checkpoint_every, subproc, started, stop_at)
    except (configs.ConfigError, RunError, MemoryError):
        if created and not started:
            _remove_empty(out)
        raise


def _remove_empty(out: Path) -> None:
    """Remove ``out`` (which this process created) if it holds nothing but the lock."""
    try:
        if not rundir.holds_run(out):
            (out / rundir.LOCK).unlink(missing_ok=True)
            out.rmdir()
    except OSError:
        pass


def _train(cfg, out, resume, force, progress, checkpoint_every, subproc, started, stop_at=None) -> dict:
    import torch

    state = prepare_run(out, cfg, resume, force)
    torch.set_num_threads(1)  # reproducible, and one core per run
    vec = vec_env(cfg, subproc)
    try:
        model = agent(cfg, vec, cfg.seed)
        rows, done = [], 0
        redo = [int(p.stem.removeprefix("evaluation_d")) for p in derived(out)
                if p.stem.removeprefix("evaluation_d").isdigit()] if not force else []
        run = _Run(cfg, out, vec)
        if state is not None:
            restore(model, vec, state, out / CHECKPOINT)
            if cfg.baselines["algo"] in configs.OFF_POLICY:
                load_buffer(out / BUFFER, model)
            rows, done, run.wall = list(state["rows"]), state["timesteps"], state["wall_s"]
            model.set_random_seed((cfg.seed + done) % configs.SEED_LIMIT)
            for i, d in enumerate(state["d"][:cfg.baselines["envs"]]):
                vec.env_method("set_phase", d, indices=[i])
        started.append(True)
        _clear(out, force)
        atomic_write(out / CONFIG, learn_config.dumps(cfg))
        rundir.write_provenance(out, provenance.record())
        rundir.write_metrics(out / METRICS, rows)
        total = cfg.steps // run.repeat
        bar = Progress(cfg.steps, what="step", rate_unit="samples", enabled=progress, start=done * run.repeat)
        recorder = _Recorder(run, rows, checkpoint_every, bar)
        if stop_at is not None:
            recorder.stop = -(-stop_at // run.repeat)
        run.t_start = time.perf_counter()
        try:
            if done < min(total, recorder.stop or total):
                model.learn(total_timesteps=total - done, callback=recorder.callback,
                            reset_num_timesteps=state is None)
            run.checkpoint(model, rows)
            bar.close()
            wall = run.wall + time.perf_counter() - run.t_start
            metrics, traj = evaluate(cfg, model, vec, d=run.phases()[0])
        except ValueError as err:  # NaN network outputs (SB3's distributions, the env's action check)
            raise _diverged(err, len(rows)) from None
        rundir.save_trajectory(out / TRAJECTORY, traj)
        result = {**metrics, "samples": int(model.num_timesteps) * run.repeat, "episodes": len(rows),
                  "train_wall_s": round(wall, 1), "algo": cfg.baselines["algo"], "seed": cfg.seed,
                  "phased": cfg.task["phased"], "task": cfg.task_name}
        write_json(out / EVALUATION, result)
        for d in redo:  # --evaluate's files described the run before it changed: redo them
            if cfg.task["phased"] or d == 1:
                write_json(out / f"evaluation_d{d}.json", evaluate(cfg, model, vec, d=d)[0])
        return result
    except KeyboardInterrupt:
        _stop_waiting(vec)
        raise
    finally:
        vec.close()


def _stop_waiting(vec) -> None:
    """After Ctrl-C inside a step of SB3's ``SubprocVecEnv``: some workers' answers are read, some
    not, and ``close`` would wait for all of them again (for ever). The workers ignore SIGINT and
    still answer ``close``, so dropping the unread answers is enough."""
    while hasattr(vec, "venv"):
        vec = vec.venv
    if getattr(vec, "waiting", False):
        vec.waiting = False


def evaluate(cfg: configs.BaselineConfig, model, vec, d: int) -> tuple[dict, dict]:
    """One episode of the deterministic policy at phase ``d`` (the noise seeded by the run's seed):
    its metrics and its trajectory."""
    from stable_baselines3.common.vec_env import VecNormalize

    b = cfg.baselines
    env, repeat = _reach_env(cfg), b["action_repeat"]
    normalize = vec.normalize_obs if isinstance(vec, VecNormalize) else (lambda o: o)
    agent_view = ExcitationIncrements(env, b["increment"]) if b["algo"] == "dqn" else None
    try:
        if cfg.task["phased"]:
            env.set_phase(d)
        obs, _ = (agent_view or env).reset(seed=cfg.seed)
        if agent_view is not None:
            obs = obs[:-agent_view.muscles]
        rows, truncated, step = [obs], False, 0
        while not truncated:
            if step % repeat == 0:
                seen = obs if agent_view is None else agent_view.observe(obs)
                action = model.predict(normalize(seen[None]), deterministic=True)[0][0]
                if agent_view is not None:  # the discrete increment, as the excitations it commands
                    action = agent_view.action(action)
            try:
                obs, _, _, truncated, info = env.step(action)
            except MuscleStateError as err:  # the policy drove a muscle where its model fails
                raise MuscleStateError(f"the evaluation episode (the deterministic policy at d = {d}) failed: "
                                       f"{err}") from None
            rows.append(obs)
            step += 1
        o = np.array(rows)
        metrics = info["episode_metrics"]
        part = env.observation_slices  # the layout of the env's model
        traj = episode_trajectory(env.task, cfg.task_name, metrics["d"], o[:, part["excitation"]],
                                  o[:, part["activation"]], o[:, part["tendon_force"]], model=env.model)
        return metrics, traj
    finally:
        env.close()


def reevaluate(out, d: int = 1) -> dict:
    """The deterministic evaluation episode of the finished run in ``out`` at phase ``d`` (d = 1:
    the precise trajectory, what a phased run's curriculum leads to), written to
    ``evaluation_d<d>.json``; the run's other files are not touched. Holds the run's lock. The
    agent is rebuilt from the run's ``config.toml`` and its weights read from ``policy.pt``
    (:func:`load_checkpoint`); a file it needs that is missing is a :class:`RunError` naming it."""
    import torch

    out = Path(out)
    if not out.is_dir():
        raise RunError(f"{out} holds no finished baseline run (no such directory)")
    for name in (CONFIG, EVALUATION, CHECKPOINT):
        if not (out / name).is_file():
            legacy = _legacy_error(out) if name == CHECKPOINT else None
            if legacy is not None:
                raise legacy
            raise RunError(f"{out} holds no finished baseline run: {out / name} is missing")
    cfg = configs.loads(read_text(out / CONFIG), str(out / CONFIG))
    if not cfg.task["phased"] and d != 1:
        raise RunError(f"{out} was trained with phased = false: its only phase is d = 1, got {d}")
    with rundir.RunLock(out):
        state = load_checkpoint(out / CHECKPOINT)
        torch.set_num_threads(1)
        vec = vec_env(cfg)
        try:
            model = agent(cfg, vec, cfg.seed, evaluation=True)
            restore(model, vec, state, out / CHECKPOINT)
            try:
                metrics, _ = evaluate(cfg, model, vec, d=d)
            except ValueError as err:  # a phase the task refuses
                raise RunError(f"--d {d}: {err}") from None
        finally:
            vec.close()
        write_json(out / f"evaluation_d{d}.json", metrics)
    return metrics
