"""One reach task's settings as one record: :class:`TaskConfig`, every task keyword with its
default written once, and :func:`task_keywords` / :func:`task_settings`, which make a domain's
task factories take it.

A factory takes the record, the keywords (each overriding the record's field) or both, beside
dm_control's ``random`` and ``environment_kwargs``::

    reach_stable(config=TaskConfig(duration=2.0), random=0)
    reach_stable(duration=2.0, random=0)                     # the same reach

Its signature (``inspect.signature``) lists every keyword with the domain's default, so configs,
the Gymnasium environment and the keyword table read them from there.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Callable

from ptl_mj.suite.evaluation import DIRECTIONS, Evaluation
from ptl_mj.suite.noise import ExecutionNoise, SensorNoise
from ptl_mj.suite.phased import STAIRCASES

DURATION = 10.0  # s, the paper's reach time t_f
PHASE_FACTOR = 0.9  # D(d) = ⌊0.9·d⌋ (at least d − 1)
SENSOR_NOISE = (SensorNoise.rate, SensorNoise.scale)  # Poisson rate λ, scale (rad or rad/s per count): SD 0.005
EXECUTION_NOISE = ExecutionNoise.v  # v in 1/N: SD 0.03 at 300 N
READINGS = {  # task keyword: its allowed values, the literal reading (the default) first (docs/method.md#readings)
    "staircase": STAIRCASES,  # eq. 13: hold θ(⌈t/d⌉·d) (leads) or θ(⌊t/d⌋·d) (lags)
    "progress_error": ("target", "precise"),  # eq. 15-16: ē_R against θ_T or against θ
    "error_signal": ("target", "region"),  # the learner's error: θ_T − θ_R, or the distance to the band [θ, θ_T]
    "sensor_count": SensorNoise.COUNTS,  # eq. 28-29: centred or raw Poisson count
}
SEEDS = 2**32  # a seed lies in [0, 2³²): numpy's RandomState (the noise, SB3's seeding) takes no other


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Every keyword of the reach tasks (the meanings: :func:`ptl_mj.suite.ptl_arm.reach_stable`;
    ``model`` and ``start``: :mod:`ptl_mj.suite.model_arm`'s only). The values are checked when the
    task is built, each error naming its keyword. A domain's own defaults (the paper arm's goal,
    Arm26's goal posture) are its ``DEFAULTS`` record."""

    model: str | None = None
    start: tuple = ()
    duration: float = DURATION
    goal: tuple | None = None
    goal_joint_angles: tuple | None = None
    phased: bool = True
    initial_d: int | None = None
    phase_rule: float | Callable = PHASE_FACTOR
    sensor_noise: tuple | None = SENSOR_NOISE
    execution_noise: float | None = EXECUTION_NOISE
    p: float = Evaluation.p
    m: float = Evaluation.m
    k: float = Evaluation.k
    e0: float = Evaluation.e0
    kappa: float = Evaluation.kappa
    staircase: str = READINGS["staircase"][0]
    progress_error: str = READINGS["progress_error"][0]
    error_signal: str = READINGS["error_signal"][0]
    sensor_count: str = READINGS["sensor_count"][0]
    directions: str = DIRECTIONS[0]


FIELDS = tuple(f.name for f in dataclasses.fields(TaskConfig))
MODEL_FILE_ONLY = ("model", "start")  # the keywords of the tasks on a model given by its file


def task_keywords(defaults: TaskConfig, keys: tuple[str, ...]) -> Callable:
    """Decorate a task factory ``name(config=None, *, random=None, environment_kwargs=None,
    **keywords)`` of the keywords ``keys`` with ``defaults``: its signature (``inspect.signature``)
    then lists every keyword with the domain's default; its body calls :func:`task_settings`."""

    def decorate(factory: Callable) -> Callable:
        kind = inspect.Parameter.KEYWORD_ONLY
        factory.__signature__ = inspect.Signature(
            [inspect.Parameter("config", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None)]
            + [inspect.Parameter(key, kind, default=getattr(defaults, key)) for key in keys]
            + [inspect.Parameter("random", kind, default=None),
               inspect.Parameter("environment_kwargs", kind, default=None)])
        factory.task_defaults, factory.task_keys = defaults, tuple(keys)
        return factory

    return decorate


def task_settings(factory: Callable, config: TaskConfig | None, keywords: dict, random, environment_kwargs) -> dict:
    """The settings a :func:`task_keywords` factory builds from: its keys of ``config`` (else of its
    defaults), each keyword overriding its field, with ``random`` and ``environment_kwargs``. An
    unknown keyword is the ``TypeError`` Python raises; a ``config`` of another type too."""
    name = factory.__name__
    if config is not None and not isinstance(config, TaskConfig):
        raise TypeError(f"{name}(): config must be a TaskConfig, got {type(config).__name__}")
    for key in keywords:
        if key not in factory.task_keys:
            raise TypeError(f"{name}() got an unexpected keyword argument {key!r}")
    record = config if config is not None else factory.task_defaults
    settings = {key: keywords.get(key, getattr(record, key)) for key in factory.task_keys}
    return {**settings, "random": random, "environment_kwargs": environment_kwargs}
