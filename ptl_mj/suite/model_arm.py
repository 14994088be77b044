"""Reaches of any Thelen-muscle MJCF (bring your own arm, ``docs/own_arm.md``): the ``ptl_arm`` tasks
on the model at ``model`` (a path; or a bundled name), N muscles and M joints read from it.

>>> from ptl_mj import suite
>>> env = suite.load("tests/data/one_joint_three_muscles.xml", "reach_stable",
...                  task_kwargs={"goal_joint_angles": [0.8]})

Keywords are :func:`ptl_mj.suite.ptl_arm.reach_stable`'s, and ``start`` (the joint angles the reach
starts from, rad; ``reach_stable``: θ = 0, or the nearest point of the joint ranges; ``reach_unstable``
needs it). ``goal_joint_angles`` (rad) or ``goal`` (the hand's (x, y, z) in m) is needed. An empty
list means "not given" (so that configs can leave them out).
"""

from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from ptl_mj.physics import model as models
from ptl_mj.suite.evaluation import Evaluation
from ptl_mj.suite.ptl_arm import (DURATION, EXECUTION_NOISE, PHASE_FACTOR, SENSOR_NOISE, ModelPhysics,
                                  TaskArgumentError, joint_angles_argument, make_environment)

SUITE = containers.TaggedTasks()
_E = Evaluation()


def _unset(value):
    return value is None or (isinstance(value, (list, tuple)) and len(value) == 0)


@SUITE.add("model")
def reach_stable(model=None, start=(), duration=DURATION, goal=None, goal_joint_angles=(), phased=True,
                 initial_d=None, phase_rule=PHASE_FACTOR, sensor_noise=SENSOR_NOISE,
                 execution_noise=EXECUTION_NOISE, p=_E.p, m=_E.m, k=_E.k, e0=_E.e0, kappa=_E.kappa,
                 staircase="ceil", progress_error="target", error_signal="target", sensor_count="centred",
                 random=None, environment_kwargs=None):
    """Reach from ``start`` (default: θ = 0 within the joint ranges) at rest; see the module doc."""
    return _make(locals(), required_start=False)


@SUITE.add("model")
def reach_unstable(model=None, start=(), duration=DURATION, goal=None, goal_joint_angles=(), phased=True,
                   initial_d=None, phase_rule=PHASE_FACTOR, sensor_noise=SENSOR_NOISE,
                   execution_noise=EXECUTION_NOISE, p=_E.p, m=_E.m, k=_E.k, e0=_E.e0, kappa=_E.kappa,
                   staircase="ceil", progress_error="target", error_signal="target", sensor_count="centred",
                   random=None, environment_kwargs=None):
    """Reach from ``start`` (needed) at rest with muscles at minimum activation; see the module doc."""
    return _make(locals(), required_start=True)


def _make(kw, required_start):
    kw = dict(kw)
    where, start = kw.pop("model"), kw.pop("start")
    if where is None:
        raise TaskArgumentError("model", "model: give the MJCF file (a path) or a bundled model name")
    if required_start and _unset(start):
        raise TaskArgumentError("start", "start: reach_unstable needs the joint angles to start from (rad)")
    for key in ("goal", "goal_joint_angles"):
        if _unset(kw[key]):
            kw[key] = None

    def load():
        try:
            return models.load_physics(where, cls=ModelPhysics)
        except ValueError as err:
            raise TaskArgumentError("model", f"model {where}: {err}") from None

    def begin(physics):
        if _unset(start):
            return np.clip(np.zeros(len(physics.joint_names())), *physics.joint_range().T)
        return joint_angles_argument(physics, "start", start)

    return make_environment(load, begin, kw)
