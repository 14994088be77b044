"""ptl-mj's dm_control domains, loadable like ``dm_control.suite``.

>>> from ptl_mj import suite
>>> env = suite.load("ptl_arm", "reach_stable", task_kwargs={"random": 0})
>>> env = suite.load("arm26", "reach_stable")  # OpenSim's Arm26
>>> env = suite.load("path/to/arm.xml", "reach_stable", task_kwargs={"goal_joint_angles": [0.5]})

The domains: ``ptl_arm`` (the paper arm, :mod:`.ptl_arm`), ``arm26`` (:mod:`.arm26`); a path to an
MJCF file is any Thelen-muscle model (:mod:`.model_arm`). ``ALL_TASKS`` lists every (domain, task)
pair of the named domains. :func:`register` adds them to ``dm_control.suite`` so that
``dm_control.suite.load("ptl_arm", ...)`` works too. :func:`domain_of` maps a config's ``model``
(``"arm"``, ``"arm26"`` or a path) to its domain and task keywords.
"""

from __future__ import annotations

import os

from dm_control.rl import control

from ptl_mj import libraries
from ptl_mj.suite import arm26, model_arm, ptl_arm

_DOMAINS = {"ptl_arm": ptl_arm, "arm26": arm26}
MODEL_DOMAINS = {"arm": "ptl_arm", "arm26": "arm26"}  # a config's bundled model names and their domains


def domain_of(model: str | os.PathLike) -> tuple[str, dict]:
    """(domain name, extra task keywords) of a model: a bundled name of :data:`MODEL_DOMAINS`, or a path
    to an MJCF file (the :mod:`.model_arm` tasks with ``model=path``)."""
    if isinstance(model, str) and model in MODEL_DOMAINS:
        return MODEL_DOMAINS[model], {}
    return os.fspath(model), {}


def task_module(domain_name: str):
    """The module whose ``SUITE`` holds a domain's task factories (a path: :mod:`.model_arm`)."""
    return _DOMAINS.get(domain_name, model_arm)

ALL_TASKS = tuple((domain, task) for domain in sorted(_DOMAINS) for task in _DOMAINS[domain].SUITE)
TASKS_BY_DOMAIN = {domain: tuple(_DOMAINS[domain].SUITE) for domain in _DOMAINS}


def load(domain_name: str, task_name: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None) -> control.Environment:
    """Build an environment, mirroring ``dm_control.suite.load``.

    ``domain_name`` may also be the path of a Thelen-muscle MJCF file (``.xml``): the tasks of
    :mod:`.model_arm` on that model. Raises ``ValueError`` listing the valid names for an unknown
    domain or task, and ``TypeError`` naming an unknown task keyword argument.
    """
    own = domain_name not in _DOMAINS and str(domain_name).endswith(".xml")
    if domain_name not in _DOMAINS and not own:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {', '.join(sorted(_DOMAINS))}, "
                         "or the path of an MJCF file (.xml)")
    tasks = (model_arm if own else _DOMAINS[domain_name]).SUITE
    if task_name not in tasks:
        raise ValueError(f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: "
                         f"{', '.join(tasks)}")
    kwargs = dict(task_kwargs or {})
    if own:
        kwargs["model"] = os.fspath(domain_name)
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    return tasks[task_name](**kwargs)


def register() -> None:
    """Make ``dm_control.suite.load("ptl_arm", task)`` work (idempotent).

    dm_control has no public registration API: its ``load`` looks domains up in the private
    dict ``dm_control.suite._DOMAINS`` (name → module with a ``SUITE``), and its task lists
    are the module constants ``ALL_TASKS`` and ``TASKS_BY_DOMAIN``. This adds our modules to
    that dict and our pairs to those constants, through :func:`ptl_mj.libraries.add_dm_control_domains`
    (the one module that reaches into libraries; if dm_control's internals change, it raises
    ``RuntimeError`` rather than half-registering).
    """
    libraries.add_dm_control_domains(_DOMAINS, ALL_TASKS, TASKS_BY_DOMAIN)
