"""The one typed config of every run: the learner's (:mod:`ptl_mj.learn.config`) and the baselines'
(:mod:`ptl_mj.baselines.config`).

- :class:`RunConfig`, what a resolved config of either schema is: a frozen record whose fields are
  read by name (``cfg.model``, ``cfg.task["kappa"]``) — the run's ``name``, its ``model`` (named at
  the top of both schemas' TOML, the one place), ``seed`` and ``[task]`` table, and each schema's
  own fields (:class:`ptl_mj.learn.config.LearnerConfig`, :class:`ptl_mj.baselines.config.BaselineConfig`);
- :class:`ConfigError`, the one error of a config that cannot be used (both modules re-export it);
- :func:`typed`, the type check of a TOML value against its default;
- :func:`task_keywords`, a ``[task]`` table as the task's keyword arguments;
- :func:`model_of`, the model of a config, resolved or as read from a file (a run directory
  written before the baselines named their model at the top has it in ``[task]``);
- :func:`parse_toml` and :func:`loads`, a run directory's ``config.toml`` read back through a
  schema's own builder.

Each schema keeps its own keys, defaults and range checks; the shared fields' defaults are here. (Not named ``ptl_mj.configs``: that is
the installed package of the bundled configs, ``train/``.)
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Callable

from ptl_mj import files

NOISES = ("sensor_noise", "execution_noise")  # the [task] keys where false turns the noise off
DEFAULT_MODEL = "arm"  # the paper arm: the model of a config that names none
_ITEMS = {"numbers": (int, float), "integers": (int,)}  # what a list default's entries may be


class ConfigError(files.InputError):
    """A config that cannot be used; the message names the file (or the option) and the key."""


def typed(source: str, key: str, default, value, items: str = "numbers", off: bool = False):
    """``value`` checked against the type of ``default``, else a :class:`ConfigError` naming
    ``source`` and ``key``. A bool is only a bool; an integer where a float is due becomes that
    float; a float must be finite; a list default takes a list of ``items`` (``"numbers"`` or
    ``"integers"``), returned as a new list; ``off``: ``false`` passes too (a noise turned off)."""
    if off and value is False:
        return False
    kind = type(default)
    if kind is list:
        if not isinstance(value, list) or not all(isinstance(v, _ITEMS[items]) and not isinstance(v, bool)
                                                  for v in value):
            raise ConfigError(f"{source}: {key} must be a list of {items}, got {value!r}")
        return list(value)
    if kind is bool or isinstance(value, bool):
        if type(value) is not kind:
            raise ConfigError(f"{source}: {key} must be {kind.__name__}, got {value!r}")
        return value
    if kind is float and isinstance(value, int):
        if abs(value) > 2**1023:
            raise ConfigError(f"{source}: {key} must be a finite number, got a {value.bit_length()}-bit integer")
        value = float(value)
    if not isinstance(value, kind):
        raise ConfigError(f"{source}: {key} must be {kind.__name__}, got {value!r}")
    if kind is float and not math.isfinite(value):
        raise ConfigError(f"{source}: {key} must be finite, got {value!r}")
    return value


DEFAULT_SEED = 0


class RunConfig:
    """A resolved config: a frozen dataclass (each schema's record derives from this) with the
    fields ``name``, ``model``, ``seed`` and ``task`` (the ``[task]`` table: ``name`` and the task's
    keywords as TOML values) beside its schema's own. Build one with the schema's loader, never by
    hand: the loader checks every value."""

    name: str
    model: str
    seed: int
    task: dict

    @property
    def task_name(self) -> str:
        return self.task["name"]

    def table(self) -> dict:
        """The config as its TOML document: a new dict, fields in order, tables copied."""
        return {f.name: copy.deepcopy(getattr(self, f.name)) for f in dataclasses.fields(self)}


def model_of(cfg) -> str:
    """The model of a config: a :class:`RunConfig`'s ``model``; of a TOML document read from a run
    directory, its top-level ``model`` (or, from a baseline run written before the model moved to
    the top, its ``[task]`` ``model``), else :data:`DEFAULT_MODEL`."""
    if isinstance(cfg, RunConfig):
        return cfg.model
    task = cfg.get("task")
    return cfg.get("model") or (task.get("model") if isinstance(task, dict) else None) or DEFAULT_MODEL


def task_keywords(table: dict) -> dict:
    """A ``[task]`` table as keywords for its task (:func:`ptl_mj.suite.load`, ``ptl_mj.gym.ReachEnv``):
    every entry but ``name``, lists as tuples, a ``false`` noise as None (off)."""
    out = {key: (tuple(v) if isinstance(v, list) else v) for key, v in table.items() if key != "name"}
    for key in NOISES:
        if out.get(key) is False:
            out[key] = None
    return out


def parse_toml(text: str, source: str) -> dict:
    """TOML text as a dict (:func:`ptl_mj.files.parse_toml`); malformed TOML is a :class:`ConfigError`."""
    try:
        return files.parse_toml(text, source)
    except files.InputError as err:
        raise ConfigError(str(err)) from None


def loads(text: str, source: str, build: Callable[[dict, str], dict]) -> dict:
    """A run directory's ``config.toml`` (or a checkpoint's copy) back as the resolved config:
    ``build(raw, source)`` of its parsed TOML, the schema's own builder and checks."""
    return build(parse_toml(text, source), source)
