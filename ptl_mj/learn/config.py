"""Experiment configs: plain TOML in ``train/`` (shipped as ``ptl_mj.configs``), validated on load.

A config has top-level ``method`` (one of :data:`METHODS`), ``seed``, ``iterations`` (K), ``model``
(``"arm"``, the paper arm, the default; ``"arm26"``; or the path of a Thelen-muscle MJCF file), and
the tables ``[task]`` (``name`` plus keyword arguments of the model's tasks: :mod:`ptl_mj.suite.ptl_arm`,
:mod:`ptl_mj.suite.arm26` or :mod:`ptl_mj.suite.model_arm`; the defaults are the model's),
``[qnet]`` (:class:`ptl_mj.learn.qnet.QNetConfig`) and ``[state]`` (the input normalisation). Every
key has a default; an unknown or mistyped key is an error naming it. The method fixes what the
paper varies: phased targets (``ptl*``) or d = 1 (``qnet*``), noise on (``*_noise``) or off; the
noise magnitudes come from ``[task]``.

A resolved config is a :class:`LearnerConfig`, the learner's :class:`ptl_mj.typed_config.RunConfig`.
The type check, the ``[task]`` table as keywords, the reading back of a run's config and
:class:`ConfigError` are :mod:`ptl_mj.typed_config`'s, shared with :mod:`ptl_mj.baselines.config`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import inspect
import os
from pathlib import Path

from ptl_mj import resources
from ptl_mj.learn.qnet import QNetConfig
from ptl_mj import files, suite, typed_config
from ptl_mj.suite import ptl_arm
from ptl_mj.suite.task_config import SEEDS
from ptl_mj.typed_config import NOISES, ConfigError, RunConfig, typed

METHODS = {  # method: (phased targets, noises)
    "qnet": (False, False),
    "qnet_noise": (False, True),
    "ptl": (True, False),
    "ptl_noise": (True, True),
}

DEFAULTS = {
    "method": "ptl_noise",
    "seed": typed_config.DEFAULT_SEED,
    "iterations": 500,
    "model": typed_config.DEFAULT_MODEL,  # "arm" (the paper arm), "arm26", or the path of an MJCF file
    "task": None,  # filled below from the task factories' signature
    "qnet": {f.name: f.default for f in QNetConfig.__dataclass_fields__.values()},
    "state": {
        "angle_scale": 1.0,  # rad per unit input
        "velocity_scale": 2.0,  # rad/s per unit input
        "error_scale": 0.1,  # rad per unit input
        "target_velocity_scale": 0.0,  # rad/s per unit input; 0: the target velocity is not an input
    },
}
TASKS = suite.TASKS_BY_DOMAIN["ptl_arm"]  # every model's tasks have these names
# not [task] keys: the record the keys fill; set by the method, the seed, the model
_NOT_IN_TASK_TABLE = ("config", "phased", "random", "environment_kwargs", "model")


@dataclasses.dataclass(frozen=True)
class LearnerConfig(RunConfig):
    """A learner's resolved config (:func:`validate`): the top-level keys and the ``[task]``,
    ``[qnet]`` and ``[state]`` tables, in the order :func:`dumps` writes them."""

    method: str
    seed: int
    iterations: int
    model: str
    name: str
    task: dict
    qnet: dict
    state: dict


def _task_defaults(model: str = typed_config.DEFAULT_MODEL) -> dict:
    """``[task]``'s defaults for ``model``: its task factories' keyword defaults (their one home), as
    TOML values (tuples as lists; ``initial_d`` None as 0, which means T; other keywords whose default
    is None, such as the paper arm's ``goal_joint_angles``, are not in the table)."""
    domain, _ = suite.domain_of(model)
    out = {"name": TASKS[0]}
    for key, param in inspect.signature(getattr(suite.task_module(domain), TASKS[0])).parameters.items():
        value = param.default
        if key in _NOT_IN_TASK_TABLE or (value is None and key != "initial_d"):
            continue
        out[key] = 0 if value is None else list(value) if isinstance(value, tuple) else value
    return out


DEFAULTS["task"] = _task_defaults()


def any_task_keys() -> dict:
    """The ``[task]`` keys of every model (the paper arm's, Arm26's, a model file's), with the first
    model's default: what an experiment's overrides may set before each run is checked on its model."""
    out = {}
    for model in ("arm", *(m for m in suite.MODEL_DOMAINS if m != "arm")):
        out.update({k: v for k, v in _task_defaults(model).items() if k not in out})
    for key, param in inspect.signature(getattr(suite.model_arm, TASKS[0])).parameters.items():
        if key not in out and key not in _NOT_IN_TASK_TABLE and (param.default is not None or key == "initial_d"):
            out[key] = param.default
    return out
DEFAULTS["qnet"]["hidden"] = list(DEFAULTS["qnet"]["hidden"])
del DEFAULTS["qnet"]["inputs"]  # follows from [state] and the model: 4M, or 5M with the target velocity
del DEFAULTS["qnet"]["outputs"]  # follows from the model: 2N


def config_dir() -> Path:
    """The bundled configs: the installed ``ptl_mj/configs`` or a checkout's ``train/``."""
    here = Path(__file__).resolve().parent.parent  # the ptl_mj package
    for candidate in (here / "configs", here.parent / "train"):
        if candidate.is_dir() and any(candidate.glob("*.toml")):
            return candidate
    raise FileNotFoundError(f"no experiment configs in {here / 'configs'} or {here.parent / 'train'}")


def available() -> list[str]:
    return sorted(p.stem for p in config_dir().glob("*.toml"))


def resolve_path(name_or_path) -> Path:
    """A bundled config by name (``ptl_noise``, ``variants/ptl_noise_kappa0.03``) or a path to a
    ``.toml`` file."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not path.is_file():
            raise FileNotFoundError(f"config file not found: {path}")
        return path
    candidate = config_dir() / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise ConfigError(f"unknown config {name_or_path!r}; bundled configs: {', '.join(available())}")
    return candidate


def read_toml(name_or_path) -> tuple[Path, dict]:
    """The file a config name or path resolves to, and its parsed TOML (UTF-8; else a :class:`ConfigError`)."""
    path = resolve_path(name_or_path)
    try:
        return path, files.read_toml(path)
    except files.InputError as err:
        raise ConfigError(str(err)) from None


def load(name_or_path) -> dict:
    """Read, merge over :data:`DEFAULTS`, validate. Returns the resolved config (a new dict)."""
    path, raw = read_toml(name_or_path)
    return validate(raw, source=str(path), name=path.stem)


def with_overrides(cfg: LearnerConfig, overrides: dict, source: str) -> LearnerConfig:
    """``cfg`` with top-level values and table entries replaced by ``overrides``, validated anew."""
    raw = cfg.table()
    for key, value in overrides.items():
        raw[key] = {**raw[key], **value} if isinstance(value, dict) else value
    return validate(raw, source=source, name=cfg.name)


NET_BYTES_PER_PARAMETER = 32  # float64 parameters, the checkpoint's copy, and room to spare


def validate(raw: dict, source: str = "config", name: str = "config") -> LearnerConfig:
    """``raw`` merged over :data:`DEFAULTS` and checked: every key and type, the seed's range, the
    network (:class:`~ptl_mj.learn.qnet.QNetConfig`, and its size against the memory available)
    and the task (built once, as training builds it). Returns the resolved config; any problem is a
    :class:`ConfigError` naming ``source`` and the key."""
    cfg = copy.deepcopy(DEFAULTS)
    cfg["name"] = _name(source, raw.get("name", name))
    if "model" in raw:
        cfg["model"] = checked_model(source, raw["model"])
        cfg["task"] = _task_defaults(cfg["model"])
    for key, value in raw.items():
        if key in ("name", "model"):
            continue
        if key == "baselines":
            raise ConfigError(f"{source}: a [baselines] table makes this a baseline's config: run it with "
                              f"python -m ptl_mj.baselines --algo ALGO --config {source} --steps N --out DIR")
        if key not in DEFAULTS:
            raise ConfigError(f"{source}: unknown key {key!r}; valid: name, {', '.join(DEFAULTS)}")
        if isinstance(DEFAULTS[key], dict):
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: [{key}] must be a table")
            for sub, v in value.items():
                if sub not in cfg[key]:
                    raise ConfigError(f"{source}: unknown key {key}.{sub!r}; valid: {', '.join(cfg[key])}")
                cfg[key][sub] = typed(source, f"{key}.{sub}", cfg[key][sub], v, off=key == "task" and sub in NOISES)
        else:
            cfg[key] = typed(source, key, DEFAULTS[key], value)
    if cfg["method"] not in METHODS:
        raise ConfigError(f"{source}: method: unknown method {cfg['method']!r}; valid: {', '.join(METHODS)}")
    if cfg["task"]["name"] not in TASKS:
        raise ConfigError(f"{source}: task.name: unknown task {cfg['task']['name']!r}; valid: {', '.join(TASKS)}")
    if cfg["iterations"] <= 0:
        raise ConfigError(f"{source}: iterations (K) must be a positive integer, got {cfg['iterations']}")
    if not 0 <= cfg["seed"] < SEEDS:
        raise ConfigError(f"{source}: seed must lie in [0, 2**32), got {cfg['seed']}")
    for key, value in cfg["state"].items():
        if not (value > 0 or (key == "target_velocity_scale" and value == 0)):
            raise ConfigError(f"{source}: state.{key} must be > 0, got {value}")
    cfg = LearnerConfig(**cfg)
    _check_qnet(cfg, source)
    _check_task(cfg, source)
    return cfg


def checked_model(source: str, value) -> str:
    """A config's ``model``: a bundled name (:data:`ptl_mj.suite.MODEL_DOMAINS`) or an existing
    ``.xml`` file; else a :class:`ConfigError` naming ``source`` and the key."""
    if not isinstance(value, str):
        raise ConfigError(f"{source}: model must be a text (a bundled model or an MJCF path), got {value!r}")
    if value in suite.MODEL_DOMAINS:
        return value
    if not value.endswith(".xml") or not os.path.isfile(value):
        raise ConfigError(f"{source}: model: {value!r} is neither a bundled model ({', '.join(suite.MODEL_DOMAINS)}) "
                          "nor an MJCF file (.xml) that exists")
    return value


@functools.lru_cache(maxsize=None)
def _shape_of(model: str, stamp) -> tuple[int, int]:
    from ptl_mj.physics import load_physics

    try:
        physics = load_physics(None if model == "arm" else model)
    except ValueError as err:
        raise ConfigError(f"model {model}: {err}") from None
    try:
        return len(physics.muscle_names()), len(physics.joint_names())
    finally:
        physics.free()


def model_shape(model: str) -> tuple[int, int]:
    """(N muscles, M joints) of a config's ``model``, read from its MJCF (once per file version)."""
    stamp = None if model in suite.MODEL_DOMAINS else os.stat(model).st_mtime_ns
    return _shape_of(model, stamp)


def _name(source, value) -> str:
    """A run's name (it names the default run directory): text without path separators or control characters."""
    if not isinstance(value, str) or not value or value in (".", "..") or len(value) > 200 \
            or any(c in "/\\" or not c.isprintable() for c in value):
        raise ConfigError(f"{source}: name must be a short text without '/', '\\' or control characters, "
                          f"got {value!r}")
    return value


def _check_qnet(cfg: LearnerConfig, source: str) -> None:
    """Each [qnet] value alone, then together (u_min < u_max); then the network's size."""
    alone = {f.name: f.default for f in QNetConfig.__dataclass_fields__.values()} | {"u_min": 0.0, "u_max": 1.0}
    for key, value in cfg.qnet.items():
        try:
            QNetConfig(**{**alone, key: tuple(value) if isinstance(value, list) else value})
        except ValueError as err:
            raise ConfigError(f"{source}: qnet.{key}: {err}") from None
    try:
        net = qnet_config(cfg)
    except ValueError as err:
        raise ConfigError(f"{source}: qnet.u_min, qnet.u_max: {err}") from None
    sizes = (net.inputs, *net.hidden, net.outputs)
    parameters = sum((n_in + 1) * n_out for n_in, n_out in zip(sizes[:-1], sizes[1:]))
    needed, available = parameters * NET_BYTES_PER_PARAMETER, resources.available_memory()
    if available is not None and needed > available:
        raise ConfigError(f"{source}: qnet.hidden = {list(net.hidden)}: a network of {parameters:,} parameters "
                          f"needs about {needed / 1e9:.3g} GB of memory; {available / 1e9:.3g} GB is available")


def _check_task(cfg: LearnerConfig, source: str) -> None:
    """Build the task once, as training will (noise values are checked even where the method turns
    the noise off), so that a bad [task] value is an error naming it before any run starts."""
    kwargs = task_kwargs(cfg)
    t = cfg.task
    if t["sensor_noise"] is not False:
        kwargs["sensor_noise"] = tuple(t["sensor_noise"])
    if t["execution_noise"] is not False:
        kwargs["execution_noise"] = t["execution_noise"]
    try:
        env = suite.load(domain(cfg), t["name"], task_kwargs=kwargs)
    except ptl_arm.TaskArgumentError as err:
        raise ConfigError(f"{source}: {', '.join(f'task.{k}' for k in err.keywords)}: {err.reason}") from None
    env.physics.free()


def steps(cfg: LearnerConfig) -> int:
    """T, control steps per iteration: the task's duration in steps of ``ptl_arm.TIMESTEP``."""
    return round(cfg.task["duration"] / ptl_arm.TIMESTEP)


def step_overrides(iterations: int | None = None, steps: int | None = None) -> dict:
    """Overrides setting K and T (the training CLI's ``--iterations``/``--steps``)."""
    out = {}
    if iterations is not None:
        out["iterations"] = iterations
    if steps is not None:
        if not 0 < steps < 2**62:
            raise ConfigError(f"--steps (T) must be a positive integer below 2**62, got {steps}")
        out["task"] = {"duration": steps * ptl_arm.TIMESTEP}
    return out


def qnet_config(cfg: LearnerConfig) -> QNetConfig:
    """The network of ``cfg``: 4M inputs (5M with the target velocity), 2N outputs for the model's
    N muscles and M joints."""
    q = dict(cfg.qnet)
    q["hidden"] = tuple(q["hidden"])
    muscles, joints = model_shape(cfg.model)
    q["inputs"] = (5 if cfg.state["target_velocity_scale"] > 0 else 4) * joints
    q["outputs"] = 2 * muscles
    return QNetConfig(**q)


def domain(cfg: LearnerConfig) -> str:
    """The ``ptl_mj.suite.load`` domain of ``cfg``'s model (a name, or the MJCF path)."""
    return suite.domain_of(cfg.model)[0]


def task_kwargs(cfg: LearnerConfig, seed: int | None = None) -> dict:
    """Keyword arguments for ``ptl_mj.suite.load(domain(cfg), cfg.task_name, ...)``."""
    phased, noisy = METHODS[cfg.method]
    kwargs = typed_config.task_keywords(cfg.task)  # lists as tuples, a false noise as None
    kwargs.update({
        "phased": phased, "initial_d": cfg.task["initial_d"] or None,
        **({} if noisy else dict.fromkeys(NOISES)),  # the method turns the noise off
        "random": cfg.seed if seed is None else seed,
    })
    return kwargs


def dumps(cfg: RunConfig | dict) -> str:
    """A resolved config (either schema's) as TOML (the subset the schemas use)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + "".join(_ESCAPES.get(c, f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
                                 for c in v) + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {v!r} as TOML")

    cfg = cfg.table() if isinstance(cfg, RunConfig) else cfg
    lines = [f"{k} = {value(v)}" for k, v in cfg.items() if not isinstance(v, dict)]
    for table, entries in cfg.items():
        if isinstance(entries, dict):
            lines += ["", f"[{table}]"] + [f"{k} = {value(v)}" for k, v in entries.items()]
    return "\n".join(lines) + "\n"


_ESCAPES = {'"': '\\"', "\\": "\\\\"}  # TOML basic strings; control characters become \uXXXX


def loads(text: str, source: str = "config") -> LearnerConfig:
    """A run directory's ``config.toml`` (or a checkpoint's config) back as the resolved config."""
    return typed_config.loads(text, source, validate)
