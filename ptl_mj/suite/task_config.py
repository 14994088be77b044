"""One reach task's settings as one record: :class:`TaskConfig`, every task keyword with its
default written once, and :func:`task_factory`, which makes a domain's task factories from it.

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


def task_factory(name: str, defaults: TaskConfig, keys: tuple[str, ...], make: Callable, doc: str) -> Callable:
    """A task factory ``name(config=None, *, random=None, environment_kwargs=None, **keywords)``
    of the keywords ``keys``: ``make(settings)`` builds the environment from the settings (``keys``
    of ``config``, else of ``defaults``, each keyword overriding its field) and ``random``,
    ``environment_kwargs`` (a dict, as the factories' ``locals()`` were)."""

    def factory(config: TaskConfig | None = None, *, random=None, environment_kwargs=None, **keywords):
        if config is not None and not isinstance(config, TaskConfig):
            raise TypeError(f"{name}(): config must be a TaskConfig, got {type(config).__name__}")
        for key in keywords:
            if key not in keys:
                raise TypeError(f"{name}() got an unexpected keyword argument {key!r}")
        record = config if config is not None else defaults
        settings = {key: keywords.get(key, getattr(record, key)) for key in keys}
        return make({**settings, "random": random, "environment_kwargs": environment_kwargs})

    kind = inspect.Parameter.KEYWORD_ONLY
    factory.__signature__ = inspect.Signature(
        [inspect.Parameter("config", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None)]
        + [inspect.Parameter(key, kind, default=getattr(defaults, key)) for key in keys]
        + [inspect.Parameter("random", kind, default=None), inspect.Parameter("environment_kwargs", kind, default=None)])
    factory.__name__ = factory.__qualname__ = name
    factory.__module__ = getattr(make, "__module__", __name__)
    factory.__doc__ = doc
    return factory
