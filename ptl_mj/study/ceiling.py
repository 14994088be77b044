"""The excitation ceiling ``u_max``: one rule, for every method, on every arm (docs/study.md,
"The excitation ceiling").

A learner whose excitations are capped below what holding its task takes cannot hold it,
whatever it learns. :func:`holding_requirement` is the largest least-effort holding activation
(:func:`ptl_mj.suite.ptl_arm.holding_activations`, static optimisation against gravity) over the
task's precise trajectory from start to goal. The rule (:func:`excitation_ceiling`):

- ``"full"`` (the rule the comparisons use): u_max = 1.0, the excitation's whole range, as the
  Stable-Baselines3 learners have; it needs no margin to be chosen, and it holds every task the
  muscles can hold (the tasks are built only if they can, ``check_can_hold``);
- ``"holding"``: the requirement plus ``margin``, capped at 1.0, for a ceiling that still bounds
  the search of the excitations to what the task needs.

Either way :func:`check` tells whether a configured u_max can hold the task: the paper arm's
u_max = 0.6 holds the paper arm's reaches (requirement 0.18 and 0.43) and not Arm26's (0.61 and
0.74). ``python -m ptl_mj.study ceiling --model arm26 --task reach_stable`` prints it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from ptl_mj import files

RULES = ("full", "holding")
MARGIN = 0.2  # of the "holding" rule: excitation above the static requirement, for moving and noise
SAMPLES = 21  # postures along the precise trajectory, start and goal included


@dataclass(frozen=True)
class Requirement:
    """The largest least-effort holding activation over a task's path, which muscle, where."""
    activation: float
    muscle: str
    theta: tuple[float, ...]  # the posture (rad) where it is largest
    fraction: float  # of the way from start (0) to goal (1)


@dataclass(frozen=True)
class Ceiling:
    """The u_max a rule gives, and the requirement it was derived from."""
    u_max: float
    rule: str
    margin: float
    requirement: Requirement


def holding_requirement(physics, start, goal, samples: int = SAMPLES) -> Requirement:
    """:class:`Requirement` over ``samples`` postures evenly along start → goal (the precise trajectory)."""
    from ptl_mj.suite.ptl_arm import holding_activations

    start, goal = np.asarray(start, float), np.asarray(goal, float)
    best = None
    for s in np.linspace(0.0, 1.0, samples):
        theta = start + s * (goal - start)
        a = holding_activations(physics, theta)[0]
        i = int(np.argmax(a))
        if best is None or a[i] > best[0]:
            best = (float(a[i]), physics.muscle_names()[i], tuple(map(float, theta)), float(s))
    return Requirement(*best)


def excitation_ceiling(requirement: Requirement, rule: str = "full", margin: float = MARGIN) -> Ceiling:
    """u_max by ``rule`` (:data:`RULES`) from a task's :class:`Requirement`."""
    if rule not in RULES:
        raise files.InputError(f"rule {rule!r}: one of {', '.join(RULES)}")
    if not (np.isfinite(margin) and margin >= 0):
        raise files.InputError(f"margin {margin!r}: a number >= 0")
    u_max = 1.0 if rule == "full" else min(1.0, requirement.activation + margin)
    return Ceiling(round(u_max, 3), rule, margin, requirement)


def task_ceiling(model: str = "arm", task: str = "reach_stable", rule: str = "full", margin: float = MARGIN,
                 **task_kwargs) -> Ceiling:
    """:func:`excitation_ceiling` of a model's task (its start and goal as the suite builds them)."""
    from ptl_mj import suite

    env = suite.load(suite.domain_of(model)[0], task, task_kwargs=task_kwargs)
    try:
        req = holding_requirement(env.physics, env.task.start, env.task.goal)
    finally:
        env.physics.free()
    return excitation_ceiling(req, rule, margin)


def check(u_max: float, requirement: Requirement) -> str | None:
    """None if ``u_max`` can hold the task, else a sentence saying why not."""
    if u_max >= requirement.activation:
        return None
    return (f"u_max = {u_max:g} is below the {requirement.activation:.2f} that {requirement.muscle} needs to "
            f"hold the arm at {np.round(requirement.theta, 3).tolist()} rad ({requirement.fraction:.0%} of the way)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.study ceiling", description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="arm", help="arm (the default), arm26, or an MJCF path")
    parser.add_argument("--task", default="reach_stable")
    parser.add_argument("--rule", default="full", choices=RULES)
    parser.add_argument("--margin", type=float, default=MARGIN, help=f"the holding rule's margin (default {MARGIN})")
    parser.add_argument("--check", type=float, metavar="U_MAX", help="exit 1 if this u_max cannot hold the task")
    args = parser.parse_args(argv)
    from ptl_mj import suite

    if args.task not in suite.task_module(suite.domain_of(args.model)[0]).SUITE:
        raise files.InputError(f"--task {args.task!r}: not a task of {args.model}")
    ceiling = task_ceiling(args.model, args.task, args.rule, args.margin)
    req = ceiling.requirement
    print(f"holding requirement: {req.activation:.3f} ({req.muscle} at {np.round(req.theta, 3).tolist()} rad)")
    print(f"qnet.u_max = {ceiling.u_max:g}  # rule {ceiling.rule!r}" + (f", margin {ceiling.margin:g}"
                                                                     if ceiling.rule == "holding" else ""))
    if args.check is not None:
        problem = check(args.check, req)
        print(problem or f"u_max = {args.check:g} holds the task")
        return 1 if problem else 0
    return 0
