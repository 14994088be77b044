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
from ptl_mj.suite.bodies import ModelPhysics
from ptl_mj.suite.reach import TaskArgumentError, joint_angles_argument, make_environment
from ptl_mj.suite.task_config import FIELDS, TaskConfig, task_keywords, task_settings

SUITE = containers.TaggedTasks()
DEFAULTS = TaskConfig(goal_joint_angles=())  # a model file's task defaults: the goal must be given
KEYS = FIELDS  # every task keyword, ``model`` and ``start`` included


def _unset(value):
    return value is None or (isinstance(value, (list, tuple)) and len(value) == 0)


@SUITE.add("model")
@task_keywords(DEFAULTS, KEYS)
def reach_stable(config: TaskConfig | None = None, *, random=None, environment_kwargs=None, **keywords):
    """Reach from ``start`` (default: θ = 0 within the joint ranges) at rest; see the module doc."""
    return _make(task_settings(reach_stable, config, keywords, random, environment_kwargs), required_start=False)


@SUITE.add("model")
@task_keywords(DEFAULTS, KEYS)
def reach_unstable(config: TaskConfig | None = None, *, random=None, environment_kwargs=None, **keywords):
    """Reach from ``start`` (needed) at rest with muscles at minimum activation; see the module doc."""
    return _make(task_settings(reach_unstable, config, keywords, random, environment_kwargs), required_start=True)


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
