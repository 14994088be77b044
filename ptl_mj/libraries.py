"""The one place that reaches into the private parts of the libraries we build on.

Each function below wraps one reach that no public API offers, and :func:`check` confirms that the
installed versions still have what the reaches need (``tests/test_libraries.py`` runs it, so an
upgrade that removes one fails there, not silently in a run):

- Stable-Baselines3 keeps its update counters in ``_n_updates`` (every algorithm) and
  ``_n_calls`` (DQN: its target network's schedule) and names the tensors it saves beside the
  parameters in ``_get_torch_save_params()``; a checkpoint that resumes bit for bit needs all three
  (:func:`sb3_counters`, :func:`set_sb3_counters`, :func:`sb3_saved_tensors`).
- dm_control's ``suite.load`` looks domains up in the private dict ``suite._DOMAINS``
  (:func:`add_dm_control_domains`).
- dm_control's viewer builds its camera in ``Application._perform_deferred_reload`` and keeps the
  pause state in ``_pause_subject`` (:func:`viewer_application`).
"""

from __future__ import annotations

from typing import Callable


def check() -> list[str]:
    """What the installed libraries lack of the reaches above (empty: everything is there)."""
    import inspect

    from dm_control import suite as dm_suite
    from stable_baselines3 import DQN
    from stable_baselines3.common.base_class import BaseAlgorithm

    missing = []
    if not isinstance(getattr(dm_suite, "_DOMAINS", None), dict):
        missing.append("dm_control.suite._DOMAINS (a dict)")
    for name in ("ALL_TASKS", "TASKS_BY_DOMAIN"):
        if not hasattr(dm_suite, name):
            missing.append(f"dm_control.suite.{name}")
    if not callable(getattr(BaseAlgorithm, "_get_torch_save_params", None)):
        missing.append("stable_baselines3 BaseAlgorithm._get_torch_save_params")
    if "self._n_calls" not in inspect.getsource(DQN) or "self._n_updates" not in inspect.getsource(BaseAlgorithm):
        missing.append("stable_baselines3's _n_updates / DQN._n_calls counters")
    try:
        from dm_control.viewer import application
    except Exception as err:  # the viewer needs a GL backend: a missing one is not a changed library
        if "GL" not in str(err) and "display" not in str(err).lower():
            missing.append(f"dm_control.viewer.application ({err})")
    else:
        if not callable(getattr(application.Application, "_perform_deferred_reload", None)):
            missing.append("dm_control.viewer.application.Application._perform_deferred_reload")
    return missing


# -- Stable-Baselines3
def sb3_counters(model) -> dict[str, int]:
    """The update counters a resumed run must continue from: ``n_updates``, and ``n_calls`` (DQN; 0 else)."""
    return {"n_updates": int(getattr(model, "_n_updates", 0)), "n_calls": int(getattr(model, "_n_calls", 0))}


def set_sb3_counters(model, n_updates: int, n_calls: int = 0) -> None:
    """Put :func:`sb3_counters`' values back into ``model``."""
    model._n_updates = int(n_updates)
    if hasattr(model, "_n_calls"):  # DQN only
        model._n_calls = int(n_calls)


def sb3_saved_tensors(model) -> list[str]:
    """The names of the tensors SB3 saves beside the modules' parameters (SAC: ``log_ent_coef``)."""
    return list(model._get_torch_save_params()[1])


# -- dm_control
def add_dm_control_domains(domains: dict, all_tasks: tuple, by_domain: dict) -> None:
    """Make ``dm_control.suite.load`` find ``domains`` (name → module with a ``SUITE``) and list
    their tasks; a ``RuntimeError`` (before anything is changed) where dm_control has changed."""
    from dm_control import suite as dm_suite

    if not isinstance(getattr(dm_suite, "_DOMAINS", None), dict):
        raise RuntimeError("this dm_control has no suite._DOMAINS dict; its domains cannot be extended "
                           "(use ptl_mj.suite.load instead)")
    dm_suite._DOMAINS.update(domains)
    dm_suite.ALL_TASKS = tuple(dict.fromkeys(tuple(dm_suite.ALL_TASKS) + tuple(all_tasks)))
    merged = dict(getattr(dm_suite, "TASKS_BY_DOMAIN", {}))
    merged.update(by_domain)
    dm_suite.TASKS_BY_DOMAIN = merged


def viewer_application(on_reload: Callable, paused: bool, **kwargs):
    """dm_control's viewer ``Application(**kwargs)`` that calls ``on_reload(viewer)`` after each
    (re)load of the environment (where the viewer builds its camera) and starts ``paused`` or not.
    Where dm_control's private names have changed the viewer still opens, with its defaults."""
    from dm_control.viewer import application

    class Application(application.Application):
        def _perform_deferred_reload(self, params):
            super()._perform_deferred_reload(params)
            viewer = getattr(self, "_viewer", None)
            if viewer is not None:
                on_reload(viewer)

    app = Application(**kwargs)
    pause = getattr(app, "_pause_subject", None)
    if pause is not None and hasattr(pause, "toggle") and pause.value != paused:
        pause.toggle()
    return app
