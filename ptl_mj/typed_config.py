"""What the two config schemas share: the learner's (:mod:`ptl_mj.learn.config`) and the baselines'
(:mod:`ptl_mj.baselines.config`).

- :class:`ConfigError`, the one error of a config that cannot be used (both modules re-export it);
- :func:`typed`, the type check of a TOML value against its default;
- :func:`task_keywords`, a ``[task]`` table as the task's keyword arguments;
- :func:`model_of`, the model a config runs on (the learner names it at the top, the baselines in ``[task]``);
- :func:`parse_toml` and :func:`loads`, a run directory's ``config.toml`` read back through a
  schema's own builder.

Each schema keeps its own keys, defaults and range checks. (Not named ``ptl_mj.configs``: that is
the installed package of the bundled configs, ``train/``.)
"""

from __future__ import annotations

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


def model_of(cfg: dict) -> str:
    """The model a resolved config runs on: the learner's top-level ``model``, the baselines'
    ``[task]`` ``model``, else :data:`DEFAULT_MODEL`."""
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
