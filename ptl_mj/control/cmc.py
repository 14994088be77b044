"""Computed muscle control (Thelen, Anderson and Delp 2003): the model-based reference.

No learning: each 1 ms control step of a reach task (any model: N muscles, M joints read from
``env.physics``) turns the tracking error into N excitations with the arm's own model. The
controller acts only through ``env.step(excitation)`` and never writes to the simulation's ``MjData``.

1. PD feedback on the reference, per joint coordinate (the paper arm's θ1, θ2):
   θ̈* = θ̈_ref + kv·(θ̇_ref − θ̇) + kp·(θ_ref − θ), with θ̈_ref = 0 on the constant-velocity
   reach and θ, θ̇, θ_ref, θ̇_ref the observation's ``joint_angles``, ``joint_velocities``,
   ``target`` and ``target_velocity`` (sensor noise included when the task adds it); the model
   below (mass matrix, moment arms, fiber states) is the simulation's own, noise-free.
2. Inverse dynamics: ``mj_inverse`` on a scratch copy of ``MjData`` with each coordinate's
   acceleration split equally among its joints (the paper arm: qacc = (θ̈1*, θ̈2*/2, θ̈2*/2): the
   elbow's two hinges move equally, as the bisector equality holds them). The generalized force g
   maps to τ_j = mean of g over the coordinate's joints by virtual work (the paper arm:
   (τ1, τ2) = (g0, (g1 + g2)/2), δθ2 = δq_upper + δq_lower with the halves equal), as
   :meth:`ptl_mj.physics.model.Physics.joint_torques` maps the muscles' forces; the equality's own
   force acts on the halves as (0, −f, f) and cancels in τ2.
3. Static optimisation: minimise Σ a_i² subject to Σ_i r_ij·F_i(a_i) = τ_j for every joint j
   (r the (N, M) moment arms, zero where a muscle does not cross a joint) and a_min ≤ a_i ≤ 1
   (SLSQP, ``scipy.optimize.minimize``), F_i linear in a (:func:`muscle_force_model`). The lower
   bound is the muscles' a_min = 0.01 rather than 0, since forces use ā = max(a, a_min)
   (paper eq. 1). A request beyond the muscles (no feasible point) takes the activations that
   come closest, by bounded least squares (``scipy.optimize.lsq_linear``), and counts as
   saturated: never NaN.
4. Inverse activation dynamics (paper eq. 1): the excitation that moves ā toward the optimum a*
   at the rate (a* − ā)/horizon, clipped to [0, 1] (clipping is counted).

``python -m ptl_mj.cmc --task reach_stable [--json] [--noise] [--out DIR]`` runs one episode on
the precise trajectory (``phased=False``, d = 1) and prints ``task.episode_metrics()`` and the
saturation counts, with :class:`ptl_mj.progress.Progress` on stderr. ``--out DIR`` writes
``trajectory.npz`` (:func:`ptl_mj.rundir.save_trajectory`, for ``python -m ptl_mj.render DIR``),
``metrics.json`` (the metrics dict) and ``cmc.json`` (task, gains, saturation counts, wall time),
each atomically (:mod:`ptl_mj.files`); existing files are kept unless ``--force``.
``python -m ptl_mj.cmc`` is the entry to :func:`main`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from scipy import optimize

from ptl_mj import suite
from ptl_mj.files import write_json
from ptl_mj.physics import muscle
from ptl_mj.physics.model import ModelIds
from ptl_mj.progress import Progress
from ptl_mj.rundir import save_trajectory
from ptl_mj.suite.rollout import record_episode

TORQUE_TOLERANCE = 1e-6  # N·m: a static-optimisation residual above this means the request was not met
TRAJECTORY, METRICS, SETTINGS = "trajectory.npz", "metrics.json", "cmc.json"


@dataclasses.dataclass(frozen=True)
class Gains:
    """PD gains per joint (the paper arm's θ1, θ2), kp in 1/s² and kv in 1/s, and the activation
    ``horizon`` in s. Gains whose values are all equal (the defaults) serve a model of any number
    of joints (:meth:`for_joints`).

    Defaults: critically damped (kv = 2·√kp) at 20 rad/s; activations asked to reach their
    optimum within 10 ms, the look-ahead of Thelen et al. (2003). Measured on reach_stable
    (mean hand error): kp = 100 gives 0.045 cm, 400 gives 0.020 cm, 1600 saturates the muscles
    for a fifth of the reach and gives 0.23 cm.
    """

    kp: tuple[float, float] = (400.0, 400.0)
    kv: tuple[float, float] = (40.0, 40.0)
    horizon: float = 0.010

    def __post_init__(self):
        bad = []
        for name in ("kp", "kv"):
            value = getattr(self, name)
            try:
                pair = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                pair = ()
            if not pair or not all(math.isfinite(v) and v >= 0 for v in pair) or \
                    (name == "kv" and len(pair) != len(self.kp)):
                bad.append(f"{name}={value!r} (finite numbers >= 0, one per joint, as many as kp)")
            else:
                object.__setattr__(self, name, pair)
        h = self.horizon
        if not (isinstance(h, (int, float)) and not isinstance(h, bool) and math.isfinite(h) and h > 0):
            bad.append(f"horizon={h!r} (a finite number of seconds > 0)")
        if not bad and not all(kp > 0 for kp in self.kp):
            bad.append(f"kp={self.kp} (each joint needs position feedback > 0)")
        if bad:
            raise ValueError("bad CMC gains: " + "; ".join(bad))

    def for_joints(self, joints: int) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kv) for a model of ``joints`` joints: as given, or one value repeated when all are equal."""
        out = []
        for name in ("kp", "kv"):
            value = getattr(self, name)
            if len(value) != joints:
                if len(set(value)) != 1:
                    raise ValueError(f"bad CMC gains: {name}={value} has {len(value)} values, the model {joints} joints")
                value = value[:1] * joints
            out.append(np.array(value))
        return out[0], out[1]


# --------------------------------------------------------------------------- the muscle as a function of a
def muscle_params(model) -> dict[str, np.ndarray]:
    """Each Thelen parameter (the fields of :class:`ptl_mj.physics.muscle.MuscleParams`, read with
    :meth:`~ptl_mj.physics.muscle.MuscleParams.unpack`) as an (N,) array in the model's muscle
    order; ``"ids"`` holds the actuator ids."""
    m = getattr(model, "ptr", model)
    ids = ModelIds.of(m).muscles
    rows = [muscle.MuscleParams.unpack(m.actuator_dynprm[i], m.actuator_biasprm[i]) for i in ids]
    out = {f.name: np.array([getattr(row, f.name) for row in rows]) for f in dataclasses.fields(muscle.MuscleParams)}
    out["ids"] = ids
    return out


def muscle_force_model(p: dict, activation, fiber_length, mtu_velocity):
    """Tendon force as a function of activation at the current fiber state: F_i(a) = a·G_i + P_i (N).

    G_i = F0·f_l(l̃)·f_v(ṽ)·cos φ and P_i = F0·f_pe(l̃)·cos φ (paper eq. 2-5, the curves of
    :mod:`ptl_mj.physics.muscle`: fiber force along the tendon, which balances the tendon force),
    with l̃ and φ of the current fiber length. The fiber velocity is the rigid-tendon one,
    l̇ce = l̇MT·cos φ: the velocity the fiber has once its force settles (the instantaneous l̇ce
    also carries the transient of the last excitation change, and tracked worse). f_v's
    activation-dependent shape c = 0.25 + 0.75·ā is frozen at the current ā, so F is linear
    in a. At rest with the fiber in equilibrium the model is exact for any a; what it leaves out
    is the fiber's own reaction (a stronger pull stretches the tendon and shortens the fiber,
    moving f_l), which the feedback absorbs. Returns (G, P), each (N,) in N.
    """
    activation, fiber_length = np.asarray(activation, float), np.asarray(fiber_length, float)
    mtu_velocity = np.asarray(mtu_velocity, float)
    gain, passive = np.empty(len(fiber_length)), np.empty(len(fiber_length))
    for i in range(len(fiber_length)):
        lopt, f0 = p["optimal_fiber_length"][i], p["max_isometric_force"][i]
        lce, cos_phi, _ = muscle.pennation(lopt, p["pennation_angle"][i], p["max_pennation_angle"][i],
                                           fiber_length[i])
        ln = lce / lopt
        a_bar = min(max(activation[i], p["minimum_activation"][i]), 1.0)
        v = mtu_velocity[i] * cos_phi / (p["max_contraction_velocity"][i] * lopt)
        f_v = muscle.force_velocity(a_bar, v, p["force_velocity_shape"][i], p["max_lengthening_force"][i],
                                    p["fv_linear_threshold"][i])
        gain[i] = f0 * muscle.active_force_length(ln, p["active_shape"][i]) * f_v * cos_phi
        passive[i] = f0 * muscle.passive_force_length(ln, p["passive_shape"][i],
                                                      p["muscle_strain_at_max_force"][i]) * cos_phi
    return gain, passive


# --------------------------------------------------------------------------- static optimisation
@dataclasses.dataclass(frozen=True)
class Allocation:
    """One static optimisation: ``activation`` (N,), the ``torque`` (M,) in N·m those activations
    give by the model, and ``feasible`` (the request met within :data:`TORQUE_TOLERANCE`)."""

    activation: np.ndarray
    torque: np.ndarray
    feasible: bool


def static_optimization(torque_matrix, torque, lower, upper, start=None) -> Allocation:
    """min Σ a_i² subject to ``torque_matrix @ a == torque`` and ``lower <= a <= upper`` (SLSQP).

    ``torque_matrix`` (M, N) holds r_ij·G_i (N·m per unit activation), ``torque`` (M,) the request
    net of passive forces; ``start`` warm-starts SLSQP. If a joint's request lies beyond what its
    muscles give at their bounds, or SLSQP finds no point meeting it within 1e-6 N·m, the bounded
    least-squares activations minimising ‖torque_matrix @ a − torque‖ (``lsq_linear``, BVLS) are
    returned with ``feasible=False``.
    """
    A, b = np.asarray(torque_matrix, float), np.asarray(torque, float)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if A.ndim != 2 or b.shape != (A.shape[0],) or lower.shape != upper.shape != (A.shape[1],):
        raise ValueError(f"torque_matrix must be (M, N) and torque (M,) for M joints and N muscles, "
                         f"got {A.shape} and {b.shape}")
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise ValueError(f"static optimisation needs finite numbers, got torque {b.tolist()} and "
                         f"torque matrix {A.tolist()}")
    scale = np.maximum(np.abs(A).max(axis=1), 1e-9)  # each joint's row in units of its strongest pull
    An, bn = A / scale[:, None], b / scale
    # each joint alone can reach no further than its muscles at their bounds: beyond that, skip SLSQP
    reach = np.sort(np.stack([A * lower, A * upper]), axis=0).sum(axis=2)
    if ((b >= reach[0] - TORQUE_TOLERANCE) & (b <= reach[1] + TORQUE_TOLERANCE)).all():
        x0 = np.clip(lower if start is None else start, lower, upper)
        res = optimize.minimize(
            lambda a: a @ a, x0, jac=lambda a: 2.0 * a, method="SLSQP", bounds=optimize.Bounds(lower, upper),
            constraints=[{"type": "eq", "fun": lambda a: An @ a - bn, "jac": lambda a: An}],
            options={"ftol": 1e-9, "maxiter": 100})
        if res.success and np.isfinite(res.x).all():
            a = np.clip(res.x, lower, upper)
            if np.abs(A @ a - b).max() <= TORQUE_TOLERANCE:
                return Allocation(a, A @ a, True)
    fit = optimize.lsq_linear(An, bn, bounds=(lower, upper), method="bvls", tol=1e-12)
    a = np.clip(fit.x, lower, upper)
    return Allocation(a, A @ a, bool(np.abs(A @ a - b).max() <= TORQUE_TOLERANCE))


def excitation_for(p: dict, activation, target, horizon):
    """Paper eq. 1 solved for u: ȧ = (u − ā)/τ = (target − ā)/horizon, so u = ā + τ·(target − ā)/horizon
    with τ = :func:`ptl_mj.physics.muscle.activation_time_constant` (rising when target > ā, so u > ā).
    Returns the excitation before clipping to [0, 1]."""
    a_bar = np.clip(activation, p["minimum_activation"], 1.0)
    target = np.asarray(target, float)
    tau = np.array([muscle.activation_time_constant(rising, a, tact, tdeact) for rising, a, tact, tdeact
                    in zip(target > a_bar, a_bar, p["activation_time_constant"], p["deactivation_time_constant"])])
    return a_bar + tau * (target - a_bar) / horizon


# --------------------------------------------------------------------------- the controller
class ComputedMuscleControl:
    """CMC as a policy for a reach environment of any model: ``controller(time_step) -> excitations``.

    Reads the model and the muscles' state from ``env.physics`` and runs inverse dynamics on its
    own ``MjData``. :attr:`log` keeps, per call: ``torque`` (τ requested, N·m),
    ``muscle_torque`` (what the optimum gives by the force model), ``feasible``,
    ``activation_target`` (a*), ``excitation_demand`` (before clipping) and ``excitation``
    (as sent, in [0, 1]).
    """

    def __init__(self, env, gains: Gains | None = None):
        self.env = env
        self.gains = Gains() if gains is None else gains
        m = env.physics.model.ptr
        self._model = m
        self._scratch = mujoco.MjData(m)
        self.params = muscle_params(m)
        ids = ModelIds.of(m)
        self._dofs = ids.dof  # each joint coordinate's dofs
        self._spans = ids.spans  # (N, M): muscle i crosses joint j
        self._actadr = m.actuator_actadr[self.params["ids"]]
        self._lower, self._upper = self.params["minimum_activation"].copy(), np.ones(len(self.params["ids"]))
        self._kp, self._kv = self.gains.for_joints(len(self._dofs))
        self.reset_log()

    def reset_log(self) -> None:
        self.log = {k: [] for k in ("torque", "muscle_torque", "feasible", "activation_target",
                                    "excitation_demand", "excitation")}
        self._previous = None

    def desired_accelerations(self, observation) -> np.ndarray:
        """θ̈* = kv·(θ̇_ref − θ̇) + kp·(θ_ref − θ) in rad/s² (θ̈_ref = 0 on the reach)."""
        return (self._kv * (observation["target_velocity"] - observation["joint_velocities"])
                + self._kp * (observation["target"] - observation["joint_angles"]))

    def inverse_dynamics(self, acceleration) -> np.ndarray:
        """τ (M,) in N·m giving joint accelerations θ̈ (M,) at the current state (``mj_inverse``
        on a scratch copy of the simulation's ``MjData``)."""
        m, s = self._model, self._scratch
        mujoco.mj_copyData(s, m, self.env.physics.data.ptr)
        s.qacc[:] = 0.0
        for value, dofs in zip(acceleration, self._dofs):
            s.qacc[dofs] = value / len(dofs)
        mujoco.mj_inverse(m, s)
        return np.array([s.qfrc_inverse[dofs].sum() / len(dofs) for dofs in self._dofs])

    def torque_model(self) -> tuple[np.ndarray, np.ndarray]:
        """(torque matrix (M, N) of r_ij·G_i in N·m per unit activation, passive torque (M,) in N·m)
        at the current state: joint j gets Σ_i r_ij·F_i(a_i) over the muscles crossing it (eq. 8)."""
        physics = self.env.physics
        d = physics.data.ptr
        G, P = muscle_force_model(self.params, d.act[self._actadr], d.act[self._actadr + 1],
                                  d.actuator_velocity[self.params["ids"]])
        r = physics.moment_arm_matrix()
        A = np.zeros(r.T.shape)
        passive = np.empty(r.shape[1])
        for j in range(r.shape[1]):
            crossing = np.flatnonzero(self._spans[:, j])
            A[j, crossing] = r[crossing, j] * G[crossing]
            passive[j] = r[crossing, j] @ P[crossing]
        return A, passive

    def __call__(self, time_step) -> np.ndarray:
        torque = self.inverse_dynamics(self.desired_accelerations(time_step.observation))
        A, passive = self.torque_model()
        alloc = static_optimization(A, torque - passive, self._lower, self._upper, start=self._previous)
        self._previous = alloc.activation
        demand = excitation_for(self.params, self.env.physics.data.act[self._actadr], alloc.activation,
                                self.gains.horizon)
        u = np.clip(demand, 0.0, 1.0)
        for key, value in (("torque", torque), ("muscle_torque", alloc.torque + passive),
                           ("feasible", alloc.feasible), ("activation_target", alloc.activation),
                           ("excitation_demand", demand), ("excitation", u)):
            self.log[key].append(value)
        return u

    def summary(self) -> dict:
        """Over the logged steps: ``saturated_steps`` (torque request beyond the muscles),
        ``clipped_excitations`` (demands outside [0, 1], counted per muscle and step), the largest
        torque residual where the request was met and the largest shortfall where it was not (N·m)."""
        n = len(self.log["feasible"])
        feasible = np.array(self.log["feasible"], bool)
        residual = (np.abs(np.array(self.log["torque"]) - np.array(self.log["muscle_torque"])).max(axis=1)
                    if n else np.zeros(0))
        demand = np.array(self.log["excitation_demand"]).reshape(-1, len(self._lower))
        return {
            "steps": n,
            "saturated_steps": int((~feasible).sum()),
            "clipped_excitations": int(((demand < 0) | (demand > 1)).sum()),
            "max_torque_residual_Nm": float(residual[feasible].max()) if feasible.any() else 0.0,
            "max_torque_shortfall_Nm": float(residual[~feasible].max()) if (~feasible).any() else 0.0,
        }


# --------------------------------------------------------------------------- one episode
def make_env(task: str = "reach_stable", duration: float | None = None, noise: bool = False, seed: int = 0,
             model: str = "arm", **task_kwargs):
    """The task of ``model`` (``"arm"``, ``"arm26"`` or an MJCF path) on its precise trajectory
    (``phased=False``: d = 1); noises off unless ``noise``; ``task_kwargs`` to the task."""
    kwargs = {"phased": False, "random": seed}
    if not noise:
        kwargs.update(sensor_noise=None, execution_noise=None)
    if duration is not None:
        kwargs["duration"] = duration
    return suite.load(suite.domain_of(model)[0], task, task_kwargs={**kwargs, **task_kwargs})


def run_episode(env, gains: Gains | None = None, task_name: str = "", progress=None, model: str | None = None):
    """One CMC episode: returns (``task.episode_metrics()``, trajectory for
    :func:`ptl_mj.rundir.save_trajectory`, :meth:`ComputedMuscleControl.summary`).

    ``progress(step, total)``, if given, is called after every control step; ``model`` is recorded in
    the trajectory unless it is the paper arm's."""
    controller = ComputedMuscleControl(env, gains)
    total = env.task.steps
    policy = controller
    if progress is not None:
        def policy(time_step):
            u = controller(time_step)
            progress(len(controller.log["feasible"]), total)
            return u
    trajectory = record_episode(env, policy, task_name, model=model)
    return env.task.episode_metrics(), trajectory, controller.summary()


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} exists and is not a directory")
    taken = [name for name in (TRAJECTORY, METRICS, SETTINGS) if (out / name).exists()]
    if taken and not force:
        raise FileExistsError(f"{out} already holds {', '.join(taken)}; pass --force to overwrite")


def main(argv=None) -> int:
    tasks = suite.TASKS_BY_DOMAIN["ptl_arm"]
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.cmc",
                                     description="Computed muscle control (Thelen, Anderson and Delp 2003) "
                                                 "on a ptl_arm task's precise trajectory: one episode, "
                                                 "its metrics.")
    parser.add_argument("--task", default="reach_stable", help=f"one of {', '.join(tasks)} (default reach_stable)")
    parser.add_argument("--model", default="arm", help="arm (the paper arm, the default), arm26, or the path of "
                        "an MJCF file")
    parser.add_argument("--goal", type=float, nargs="+", metavar="RAD", help="goal joint angles in rad (needed "
                        "for a model of one's own)")
    parser.add_argument("--duration", type=float, help="reach time in s (default: the task's, 10 s)")
    parser.add_argument("--noise", action="store_true", help="turn on the task's default sensor and execution noise")
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    parser.add_argument("--kp", type=float, nargs="+", metavar="KP", help="position gain(s) in 1/s², one or "
                        "one per joint (default 400)")
    parser.add_argument("--kv", type=float, nargs="+", metavar="KV", help="velocity gain(s) in 1/s (default 40)")
    parser.add_argument("--horizon", type=float, help="activation horizon in s (default 0.01)")
    parser.add_argument("--out", type=Path, help=f"write {TRAJECTORY}, {METRICS} and {SETTINGS} here")
    parser.add_argument("--force", action="store_true", help="overwrite those files in --out")
    parser.add_argument("--json", action="store_true", help="end with the metrics as one line of JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.task not in tasks:
        parser.error(f"unknown task {args.task!r}; valid tasks: {', '.join(tasks)}")
    defaults = Gains()
    try:
        gains = Gains(kp=_per_joint(args.kp, defaults.kp), kv=_per_joint(args.kv, defaults.kv),
                      horizon=defaults.horizon if args.horizon is None else args.horizon)
    except ValueError as err:
        parser.error(str(err))
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--duration must be a positive number of seconds, got {args.duration}")
    try:
        if args.out is not None:
            _check_out(args.out, args.force)
        extra = {} if args.goal is None else {"goal_joint_angles": tuple(args.goal)}
        env = make_env(args.task, args.duration, args.noise, args.seed, model=args.model, **extra)
        ComputedMuscleControl(env, gains)  # the gains fit the model's joints
    except (FileExistsError, FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
        bar = Progress(env.task.steps, what="step", count_unit="steps", enabled=not args.quiet)
        start = time.perf_counter()
        metrics, trajectory, summary = run_episode(env, gains, args.task, model=args.model,
                                                   progress=None if args.quiet else lambda step, _: bar.update(step))
        wall = time.perf_counter() - start
        bar.close()
    except OSError as err:
        print(f"error: cannot write to --out {args.out}: {err.strerror or err}", file=sys.stderr)
        return 2
    finally:
        env.physics.free()
    for key, value in metrics.items():
        print(f"{key}: {value:.6g}" if isinstance(value, float) else f"{key}: {value}")
    print(f"saturation: {summary['saturated_steps']} of {summary['steps']} steps asked for more torque than "
          f"the muscles have (largest shortfall {summary['max_torque_shortfall_Nm']:.3g} N·m); "
          f"{summary['clipped_excitations']} excitations clipped to [0, 1]")
    print(f"wall time: {wall:.1f} s for {summary['steps']} steps", file=sys.stderr)
    if args.out is not None:
        save_trajectory(args.out / TRAJECTORY, trajectory)
        write_json(args.out / METRICS, metrics)
        model = {} if args.model == "arm" else {"model": args.model}
        write_json(args.out / SETTINGS, {"method": "cmc", **model, "task": args.task, "duration": env.task.steps
                                          * env.task.timestep, "noise": args.noise, "seed": args.seed,
                                          "gains": dataclasses.asdict(gains), **summary,
                                          "wall_s": round(wall, 3)})
        print(f"wrote {args.out / TRAJECTORY}, {args.out / METRICS}, {args.out / SETTINGS}", file=sys.stderr)
    if args.json:
        print(json.dumps(metrics))
    return 0


def _per_joint(values, default):
    if values is None:
        return default
    return tuple(values) * len(default) if len(values) == 1 else tuple(values)


if __name__ == "__main__":
    sys.exit(main())
