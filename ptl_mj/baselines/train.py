"""Stable-Baselines3 PPO and SAC on the ``ptl_arm`` reaches, written as ``ptl_mj.train`` writes runs.

The run directory (:mod:`ptl_mj.rundir`'s files where they exist):

======================  =======================================================================
file                    contents
======================  =======================================================================
``config.toml``         the resolved config (:mod:`ptl_mj.baselines.config`)
``metrics.csv``         one row per training episode (env 0's, then env 1's… in the order they
                        end), columns :data:`ptl_mj.rundir.COLUMNS`; ``iteration`` counts episodes
``model.zip``           the SB3 model (``PPO.load`` / ``SAC.load``)
``vecnormalize.pkl``    the observation normaliser's statistics (with ``normalize_obs``)
``replay_buffer.pkl``   SAC's replay buffer (for resuming)
``state.json``          the resume point: agent steps done, metrics rows, each env's phase d
``trajectory.npz``      one deterministic evaluation episode after training (``figures``, ``render``)
``evaluation.json``     that episode's metrics, samples and wall time
``evaluation_d1.json``  (:func:`reevaluate`) the trained policy's episode at another phase, here
                        d = 1: a phased run's policy on the precise trajectory
======================  =======================================================================

A checkpoint (model, normaliser, buffer, then ``state.json`` last) is written after every
``checkpoint_every`` training episodes and at the end. ``resume`` continues from it: the model,
its optimiser, the normaliser, SAC's buffer and the phases come back; the episode that was running
is restarted, PPO's partly filled rollout is collected again, and the random streams restart from
a seed derived from the step count, so a resumed run is reproducible but not bit-identical to an
uninterrupted one. A run with the same config and seed is bit-identical (except ``wall_s``).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import gymnasium
import numpy as np

from ptl_mj import rundir
from ptl_mj.baselines import config as configs
from ptl_mj.files import atomic_output, atomic_write, read_text, write_json
from ptl_mj.gym import OBSERVATION_SLICES, ReachEnv
from ptl_mj.learn import config as learn_config
from ptl_mj.progress import Progress
from ptl_mj.rundir import COLUMNS, CONFIG, METRICS, TRAJECTORY, RunError
from ptl_mj.suite.rollout import episode_trajectory

MODEL, NORMALIZER, BUFFER, STATE, EVALUATION = ("model.zip", "vecnormalize.pkl", "replay_buffer.pkl",
                                                "state.json", "evaluation.json")
_OUTPUTS = (METRICS, MODEL, NORMALIZER, BUFFER, STATE, TRAJECTORY, EVALUATION)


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


def _reach_env(cfg: dict) -> ReachEnv:
    b = cfg["baselines"]
    return ReachEnv(task=cfg["task"]["name"], reward=b["reward"], symmetric_actions=b["symmetric_actions"],
                    **configs.task_kwargs(cfg))


def check_task(cfg: dict, source: str) -> None:
    """Build the task once, so that a keyword it rejects is a :class:`~ptl_mj.baselines.config.ConfigError`."""
    try:
        _reach_env(cfg).close()
    except (TypeError, ValueError) as err:
        raise configs.ConfigError(f"{source}: {err}") from None


def make_env(cfg: dict) -> gymnasium.Env:
    """The training environment of ``cfg`` (with :class:`ActionRepeat` when ``action_repeat`` > 1)."""
    env, k = _reach_env(cfg), cfg["baselines"]["action_repeat"]
    return ActionRepeat(env, k) if k > 1 else env


def _agent(cfg: dict, env, seed: int):
    from stable_baselines3 import PPO, SAC

    b = cfg["baselines"]
    common = {"learning_rate": b["learning_rate"], "gamma": b["gamma"], "seed": seed, "device": "cpu",
              "verbose": 0}
    if b["algo"] == "ppo":
        return PPO("MlpPolicy", env, n_steps=b["n_steps"], batch_size=b["batch_size"], n_epochs=b["n_epochs"],
                   gae_lambda=b["gae_lambda"], clip_range=b["clip_range"], ent_coef=b["ent_coef"],
                   policy_kwargs={"net_arch": list(b["net"]), "log_std_init": b["log_std_init"]}, **common)
    agent_steps = cfg["steps"] // b["action_repeat"]
    return SAC("MlpPolicy", env, buffer_size=min(b["buffer_size"], agent_steps), batch_size=b["batch_size"],
               learning_starts=b["learning_starts"], tau=b["tau"], train_freq=b["train_freq"],
               gradient_steps=b["gradient_steps"], ent_coef=b["ent_coef"],
               policy_kwargs={"net_arch": list(b["net"])}, **common)


def _load_agent(cfg: dict, path: Path, env):
    from stable_baselines3 import PPO, SAC

    return (PPO if cfg["baselines"]["algo"] == "ppo" else SAC).load(path, env=env, device="cpu")


def _vec_env(cfg: dict, normalizer: Path | None = None, subproc: bool = False):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    b = cfg["baselines"]
    fns = [lambda: make_env(cfg)] * b["envs"]
    vec = SubprocVecEnv(fns, start_method="forkserver") if subproc else DummyVecEnv(fns)
    if not (b["normalize_obs"] or b["normalize_reward"]):
        return vec
    if normalizer is not None and normalizer.is_file():
        return VecNormalize.load(str(normalizer), vec)
    return VecNormalize(vec, norm_obs=b["normalize_obs"], norm_reward=b["normalize_reward"], gamma=b["gamma"])


def _differ(a: dict, b: dict) -> list[str]:
    """Keys whose values differ between two resolved configs, ignoring ``steps`` (a run may be extended)."""
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if key == "steps":
            continue
        if isinstance(va, dict) and isinstance(vb, dict):
            out += [f"{key}.{k}" for k in sorted(set(va) | set(vb)) if va.get(k) != vb.get(k)]
        elif va != vb:
            out.append(key)
    return out


def prepare_run(out: Path, cfg: dict, resume: bool, force: bool) -> dict | None:
    """Check the run directory before any work; returns the saved state to resume from, if any."""
    if resume and force:
        raise RunError("--resume and --force exclude each other")
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} exists and is not a directory")
    state = None
    if resume:
        if not (out / CONFIG).is_file():
            raise RunError(f"nothing to resume: {out} holds no {CONFIG}")
        saved = configs.loads(read_text(out / CONFIG), str(out / CONFIG))
        differ = _differ(saved, cfg)
        if differ:
            raise RunError(f"cannot resume {out}: its config differs in {', '.join(differ)}")
        if (out / STATE).is_file():
            try:
                state = json.loads(read_text(out / STATE))
                state["timesteps"], state["rows"], state["d"] = int(state["timesteps"]), state["rows"], state["d"]
            except (ValueError, KeyError, TypeError) as err:
                raise RunError(f"{out / STATE} is corrupt ({err})") from None
            if not (out / MODEL).is_file():
                raise RunError(f"{out / STATE} has no {MODEL} beside it")
    elif rundir.holds_run(out) and not force:
        raise RunError(f"{out} already holds a run; pass --resume to continue it or --force to overwrite it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunError(f"cannot write to --out {out}: {err.strerror or err}") from err
    if force:
        for name in _OUTPUTS:
            (out / name).unlink(missing_ok=True)
    return state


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
        if not ended and model.num_timesteps % 1000:
            return True
        samples = model.num_timesteps * self.run.repeat
        last = self.rows[-1] if self.rows else None
        self.bar.update(min(samples, self.run.cfg["steps"]),
                        f"episodes={len(self.rows)}" + (f"  d={last['d']}  err={last['mean_hand_error_cm']:.2f} cm"
                                                        if last else ""))
        return True


class _Run:
    def __init__(self, cfg, out, vec):
        self.cfg, self.out, self.vec = cfg, out, vec
        self.repeat = cfg["baselines"]["action_repeat"]
        self.wall = 0.0

    def phases(self) -> list[int]:
        return [int(d) for d in self.vec.get_attr("d")]

    def checkpoint(self, model, rows) -> None:
        from stable_baselines3.common.vec_env import VecNormalize

        with atomic_output(self.out / MODEL) as tmp:
            model.save(tmp)
        if isinstance(self.vec, VecNormalize):
            with atomic_output(self.out / NORMALIZER) as tmp:
                self.vec.save(str(tmp))
        if self.cfg["baselines"]["algo"] == "sac":
            with atomic_output(self.out / BUFFER) as tmp:
                model.save_replay_buffer(tmp)
        rundir.write_metrics(self.out / METRICS, rows)
        write_json(self.out / STATE, {"timesteps": int(model.num_timesteps), "rows": rows, "d": self.phases(),
                                      "wall_s": round(self.wall + time.perf_counter() - self.t_start, 3)})


def train(cfg: dict, out, resume: bool = False, force: bool = False, progress: bool = True,
          checkpoint_every: int = 1, subproc: bool = False) -> dict:
    """Train ``cfg`` in ``out`` (or continue it); returns the evaluation episode's metrics.

    ``out`` is locked while it runs (:class:`ptl_mj.rundir.RunLock`): a second writer fails at once.
    ``subproc`` steps the ``envs`` environments in worker processes (SB3's ``SubprocVecEnv``)
    instead of in this one (``DummyVecEnv``); the results are the same either way."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} exists and is not a directory")
    with rundir.RunLock(out):
        return _train(cfg, out, resume, force, progress, checkpoint_every, subproc)


def _train(cfg, out, resume, force, progress, checkpoint_every, subproc) -> dict:
    import torch

    state = prepare_run(out, cfg, resume, force)
    torch.set_num_threads(1)  # reproducible, and one core per run
    vec = _vec_env(cfg, out / NORMALIZER if state else None, subproc)
    run = _Run(cfg, out, vec)
    try:
        rows, done = [], 0
        if state is not None:
            model = _load_agent(cfg, out / MODEL, vec)
            if cfg["baselines"]["algo"] == "sac" and (out / BUFFER).is_file():
                model.load_replay_buffer(out / BUFFER)
            rows, done, run.wall = list(state["rows"]), int(state["timesteps"]), float(state.get("wall_s", 0.0))
            model.num_timesteps = done
            model.set_random_seed(cfg["seed"] + done)
            for i, d in enumerate(state["d"][:cfg["baselines"]["envs"]]):
                vec.env_method("set_phase", d, indices=[i])
        else:
            model = _agent(cfg, vec, cfg["seed"])
        atomic_write(out / CONFIG, learn_config.dumps(cfg))
        rundir.write_metrics(out / METRICS, rows)
        total = cfg["steps"] // run.repeat
        bar = Progress(cfg["steps"], what="step", rate_unit="samples", enabled=progress, start=done * run.repeat)
        recorder = _Recorder(run, rows, checkpoint_every, bar)
        run.t_start = time.perf_counter()
        if done < total:
            model.learn(total_timesteps=total - done, callback=recorder.callback, reset_num_timesteps=state is None)
        run.checkpoint(model, rows)
        bar.close()
        wall = run.wall + time.perf_counter() - run.t_start
        metrics, traj = evaluate(cfg, model, vec, d=run.phases()[0])
        rundir.save_trajectory(out / TRAJECTORY, traj)
        result = {**metrics, "samples": int(model.num_timesteps) * run.repeat, "episodes": len(rows),
                  "train_wall_s": round(wall, 1), "algo": cfg["baselines"]["algo"], "seed": cfg["seed"],
                  "phased": cfg["task"]["phased"], "task": cfg["task"]["name"]}
        write_json(out / EVALUATION, result)
        return result
    finally:
        vec.close()


def evaluate(cfg: dict, model, vec, d: int) -> tuple[dict, dict]:
    """One episode of the deterministic policy at phase ``d`` (the noise seeded by the run's seed):
    its metrics and its trajectory."""
    from stable_baselines3.common.vec_env import VecNormalize

    env, repeat = _reach_env(cfg), cfg["baselines"]["action_repeat"]
    normalize = vec.normalize_obs if isinstance(vec, VecNormalize) else (lambda o: o)
    try:
        if cfg["task"]["phased"]:
            env.set_phase(d)
        obs, _ = env.reset(seed=cfg["seed"])
        rows, truncated, step = [obs], False, 0
        while not truncated:
            if step % repeat == 0:
                action = model.predict(normalize(obs[None]), deterministic=True)[0][0]
            obs, _, _, truncated, info = env.step(action)
            rows.append(obs)
            step += 1
        o = np.array(rows)
        metrics = info["episode_metrics"]
        traj = episode_trajectory(env.task, cfg["task"]["name"], metrics["d"], o[:, OBSERVATION_SLICES["excitation"]],
                                  o[:, OBSERVATION_SLICES["activation"]], o[:, OBSERVATION_SLICES["tendon_force"]])
        return metrics, traj
    finally:
        env.close()


def reevaluate(out, d: int = 1) -> dict:
    """The deterministic evaluation episode of the finished run in ``out`` at phase ``d`` (d = 1:
    the precise trajectory, what a phased run's curriculum leads to), written to
    ``evaluation_d<d>.json``; the run's other files are not touched. Holds the run's lock."""
    out = Path(out)
    if not (out / EVALUATION).is_file() or not (out / MODEL).is_file():
        raise RunError(f"{out} holds no finished baseline run (no {EVALUATION} and {MODEL})")
    cfg = configs.loads(read_text(out / CONFIG), str(out / CONFIG))
    if not cfg["task"]["phased"] and d != 1:
        raise RunError(f"{out} was trained with phased = false: its only phase is d = 1, got {d}")
    with rundir.RunLock(out):
        vec = _vec_env(cfg, out / NORMALIZER)
        try:
            metrics, _ = evaluate(cfg, _load_agent(cfg, out / MODEL, vec), vec, d=d)
        finally:
            vec.close()
        write_json(out / f"evaluation_d{d}.json", metrics)
    return metrics
