"""Any model through the whole package: OpenSim's Arm26 and a small arm of one's own
(tests/data/one_joint_three_muscles.xml: one joint, three muscles) are loaded, given tasks, trained
(the compiled episode step for step as ``env.step``) and rendered; bad models are refused by name."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

from ptl_mj import suite
from ptl_mj.learn import config as configs
from ptl_mj.learn import train
from ptl_mj.physics import load_physics
from ptl_mj.rundir import load_trajectory
from ptl_mj.suite.rollout import record_episode

ROOT = Path(__file__).resolve().parents[1]
OWN = ROOT / "tests" / "data" / "one_joint_three_muscles.xml"
OWN_GOAL = [0.8]
MODELS = {"arm26": {}, str(OWN): {"goal_joint_angles": OWN_GOAL}}


def small(model, iterations=2, duration=0.1, method="ptl_noise", **task):
    raw = {"method": method, "model": model, "iterations": iterations,
           "task": {"name": "reach_stable", "duration": duration, "initial_d": 20, **task}}
    if model == str(OWN):
        raw["task"]["goal_joint_angles"] = OWN_GOAL
    return configs.validate(raw, name="small")


def test_the_own_model_loads_with_its_names_and_structure():
    physics = load_physics(OWN)
    try:
        assert physics.muscle_names() == ("flexor", "long_flexor", "extensor")
        assert physics.joint_names() == ("elbow",)
        assert physics.muscle_spans().tolist() == [[True], [True], [True]]
    finally:
        physics.free()


@pytest.mark.parametrize("domain", ["arm26", str(OWN)])
@pytest.mark.parametrize("task", ["reach_stable", "reach_unstable"])
def test_tasks_have_the_models_shapes(domain, task):
    kwargs = dict(MODELS[domain], duration=0.02, random=0)
    if domain == str(OWN) and task == "reach_unstable":
        kwargs["start"] = [1.2]
    env = suite.load(domain, task, task_kwargs=kwargs)
    try:
        n, m = len(env.physics.muscle_names()), len(env.physics.joint_names())
        assert env.action_spec().shape == (n,) and env.reward_spec().shape == (n, 2)
        ts = env.reset()
        assert ts.observation["joint_angles"].shape == (m,) and ts.observation["tendon_force"].shape == (n,)
        while not ts.last():
            ts = env.step(np.full(n, 0.2))
        assert np.isfinite(ts.reward).all()
        metrics = env.task.episode_metrics()
        assert np.isfinite(metrics["mean_hand_error_cm"])
    finally:
        env.physics.free()


def test_arm26_tasks_take_ptl_arms_keywords():
    import inspect

    from ptl_mj.suite import arm26, ptl_arm

    paper = set(inspect.signature(ptl_arm.reach_stable).parameters)
    assert paper == set(inspect.signature(arm26.reach_stable).parameters)
    assert paper == set(inspect.signature(arm26.reach_unstable).parameters)


def test_an_arm26_hand_goal_is_solved_and_reached_in_joint_space():
    env = suite.load("arm26", "reach_stable", task_kwargs={"duration": 0.02})
    try:
        hand = env.physics.hand_at(np.array([0.5, 1.0]))
    finally:
        env.physics.free()
    env = suite.load("arm26", "reach_stable", task_kwargs={"duration": 0.02, "goal": hand.tolist()})
    try:
        np.testing.assert_allclose(env.physics.hand_at(env.task.goal), hand, atol=1e-6)
    finally:
        env.physics.free()


@pytest.mark.parametrize("model", ["arm26", str(OWN)])
def test_a_short_training_writes_a_run(tmp_path, model):
    cfg = small(model, method="qnet_noise")
    rows = train.train(cfg, tmp_path / "run", progress=False)
    assert len(rows) == 2 and all(np.isfinite(r["mean_hand_error_cm"]) for r in rows)
    traj = load_trajectory(tmp_path / "run" / "trajectory.npz")
    n = 6 if model == "arm26" else 3
    assert traj["excitation"].shape == (101, n) and traj["theta"].shape == (101, 2 if model == "arm26" else 1)
    again = configs.loads((tmp_path / "run" / "config.toml").read_text())
    assert again.model == model


def test_a_config_names_a_model_that_is_not_one(tmp_path):
    with pytest.raises(configs.ConfigError, match="model: 'nowhere.xml' is neither a bundled model"):
        configs.validate({"model": "nowhere.xml"}, source="c.toml")
    with pytest.raises(configs.ConfigError, match=r"unknown key task.'goal'"):
        configs.validate({"model": "arm26", "task": {"goal": [0.1, 0.2, 0.3]}}, source="c.toml")


# -- models the checks refuse, each naming the element

def _variant(tmp_path, old, new, count=1):
    text = OWN.read_text()
    assert text.count(old) >= 1, old
    path = tmp_path / "variant.xml"
    path.write_text(text.replace(old, new, count))
    return path


def test_a_tendon_without_a_muscle_is_named(tmp_path):
    path = _variant(tmp_path, "  </tendon>", '    <spatial name="loose">\n      <site site="flexor_origin"/>\n'
                    '      <site site="flexor_insertion"/>\n    </spatial>\n  </tendon>')
    with pytest.raises(ValueError, match="tendon 'loose' has no muscle"):
        load_physics(path)


def test_a_muscle_on_no_joint_is_named(tmp_path):
    path = _variant(tmp_path, '<site site="flexor_insertion"/>', '<site site="long_flexor_origin"/>')
    with pytest.raises(ValueError, match="muscle 'flexor' spans no joint"):
        load_physics(path)


def test_muscles_too_weak_to_hold_the_goal_are_named(tmp_path):
    path = _variant(tmp_path, 'dynprm="300', 'dynprm="3')
    path.write_text(path.read_text().replace('dynprm="200', 'dynprm="2'))
    with pytest.raises(suite.ptl_arm.TaskArgumentError,
                       match=r"goal_joint_angles: the muscles cannot hold the arm at \[0.8\] rad against gravity: joint .elbow. needs"):
        suite.load(str(path), "reach_stable", task_kwargs={"goal_joint_angles": OWN_GOAL})


def test_a_joint_its_muscles_move_one_way_only_is_named(tmp_path):
    text = OWN.read_text()
    text = re.sub(r'    <general name="extensor".*?/>\n', "", text, flags=re.S)
    text = re.sub(r'    <spatial name="extensor">.*?</spatial>\n', "", text, flags=re.S)
    path = tmp_path / "no_extensor.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match="joint 'elbow': no muscle decreases its angle"):
        suite.load(str(path), "reach_stable", task_kwargs={"goal_joint_angles": OWN_GOAL})


# -- Gymnasium

def test_arm26_gymnasium_ids_have_its_shapes():
    import gymnasium

    import ptl_mj.gym  # noqa: F401 (registers the ids)

    for env_id in ("ptl_mj/Arm26ReachStable-v0", "ptl_mj/Arm26ReachUnstable-v0"):
        env = gymnasium.make(env_id, duration=0.02, reward="hand")
        try:
            obs, _ = env.reset(seed=0)
            slices = env.unwrapped.observation_slices
            assert env.action_space.shape == (6,) and obs.shape == env.observation_space.shape == (28,)
            assert slices["tendon_force"] == slice(22, 28)
            for _ in range(20):
                obs, reward, _, truncated, info = env.step(env.action_space.sample())
            assert truncated and reward <= 0 and info["evaluation"].shape == (6, 2)
        finally:
            env.close()


def test_an_own_model_in_gymnasium():
    import gymnasium

    import ptl_mj.gym  # noqa: F401

    env = gymnasium.make("ptl_mj/ReachStable-v0", model=str(OWN), goal_joint_angles=OWN_GOAL, duration=0.02)
    try:
        obs, _ = env.reset(seed=0)
        assert env.action_space.shape == (3,) and obs.shape == (1 * 5 + 3 * 3,)
    finally:
        env.close()


# -- render

@pytest.mark.parametrize("model", ["arm26", str(OWN)])
def test_a_trained_run_renders_with_every_muscle(tmp_path, model, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "osmesa"))
    from ptl_mj.viz import presets, render
    from ptl_mj.viz.gl import require_gl

    cfg = small(model, iterations=1, duration=0.1)
    train.train(cfg, tmp_path / "run", progress=False)
    traj = load_trajectory(tmp_path / "run" / "trajectory.npz")
    assert traj["model"] == model
    preset = presets.from_dict({"width": 160, "height": 120, "fps": 30, "samples": 0, "overlay": "panel",
                                "panel_width": 160}, name="tiny")
    stats = render.render([tmp_path / "run"], tmp_path / "run.mp4", preset=preset, progress=False)
    assert stats["frames"] == 4 and stats["width"] == 320 and (tmp_path / "run.mp4").stat().st_size > 0
    require_gl()
    from ptl_mj.viz.scene import ArmView

    with ArmView(preset, 120, 160, model=model) as view:
        n = len(view.muscle_names())
        assert len(view.tendons) == n
        low = view.draw(traj["theta"][0], traj["theta_target"][0], np.zeros(n))
        high = view.draw(traj["theta"][0], traj["theta_target"][0], np.ones(n))
        assert (low != high).any()  # every tendon coloured by its activation


@pytest.mark.parametrize("model", ["arm26", str(OWN)])
def test_one_frame_shows_the_target_marker_and_a_panel_bar_per_muscle(model, monkeypatch):
    """Off screen, one picture: no ghost arm in these models, so the target posture's hand is marked
    (the preset's ``ghost``); the side panel has one bar per muscle of the model, in its order."""
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "osmesa"))
    from ptl_mj.viz import presets
    from ptl_mj.viz.gl import require_gl

    require_gl()
    from ptl_mj.viz import overlay, render
    from ptl_mj.viz.scene import ArmView

    size = {"width": 320, "height": 240, "samples": 0, "target_path": False, "hand_trail": False}
    shown, hidden = (presets.from_dict({**size, "ghost": ghost}, name="one") for ghost in (True, False))
    pictures = []
    for preset in (shown, hidden):
        with ArmView(preset, 240, 320, model=model) as view:
            assert not view.ghost
            names, joints = view.muscle_names(), view.joint_names()
            lo, hi = view.physics.joint_range().T
            theta, target = lo + 0.3 * (hi - lo), lo + 0.6 * (hi - lo)
            pictures.append(view.draw(theta, target, np.full(len(names), 0.5)))
            hand = view.hand_at(np.array([theta, target]))
    assert pictures[0].shape == (240, 320, 3) and (pictures[0] != pictures[1]).any()  # the marker
    n, m = len(names), len(joints)
    steps = n + 1  # sample 0: every activation 0; sample i + 1: muscle i's alone 1 (nothing else moves)
    traj = {"t": np.zeros(steps), "theta": np.tile(theta, (steps, 1)), "theta_target": np.tile(target, (steps, 1)),
            "theta_precise": np.tile(target, (steps, 1)), "activation": np.vstack([np.zeros(n), np.eye(n)]),
            "d": 1, "task": "reach_stable"}
    def hand_at(angles):  # the arm holds still at theta, the target at target
        return np.where(np.isclose(angles, theta).all(axis=-1)[:, None], hand[0], hand[1])

    motion = render.Motion.from_trajectory(traj, "one", hand_at, names, joints)
    assert motion.muscles == names and motion.joints == joints and motion.theta.shape == (steps, m)
    panel = overlay.Panel(motion, 320, 480)
    rest = panel.draw(0)
    rows = [np.flatnonzero((panel.draw(i + 1) != rest).any(axis=(1, 2))) for i in range(n)]
    assert all(len(r) for r in rows) and all(a.max() < b.min() for a, b in zip(rows, rows[1:]))  # n bars, top down
    with pytest.raises(ValueError, match=f"the model has {n}"):
        render.Motion.from_trajectory({**traj, "activation": traj["activation"][:, :-1]}, "one", hand_at, names,
                                      joints)
    assert len(set(overlay.short_names(names))) == n  # the compare view's labels tell the muscles apart


# -- figures

@pytest.mark.slow  # renders figures
@pytest.mark.parametrize("model", ["arm26", str(OWN)])
def test_figures_of_a_models_runs_take_the_method_from_the_config_and_draw_every_muscle(tmp_path, model,
                                                                                         monkeypatch):
    """Runs named as an experiment names them on another model (``arm26_ptl_noise``, in folders whose
    names say nothing) make Figs. 6-9 with every muscle and joint of the model."""
    from ptl_mj.viz import figures

    for name, method, seeds in (("m_qnet", "qnet", (0,)), ("m_ptl_noise", "ptl_noise", (0, 1))):
        for seed in seeds:
            cfg = configs.with_overrides(small(model, method=method), {"name": name, "seed": seed}, "test")
            train.train(cfg, tmp_path / "runs" / f"run{method[0]}{seed}", progress=False)
    drawn = {}
    save = figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, path: drawn.setdefault(path.name, fig) and save(fig, path))
    written = figures.make_figures([tmp_path / "runs"], tmp_path / "figs")
    assert {p.name for p in written} == {"fig6_error.png", "fig7_allowed_error.png", "fig8_excitation_force.png",
                                         "fig9_postures.png", figures.PROVENANCE}
    assert "runp0, runp1, runq0" in (tmp_path / "figs" / figures.PROVENANCE).read_text()  # its runs, by folder
    physics = load_physics(model)
    muscles, joints = physics.muscle_names(), physics.joint_names()
    physics.free()
    error = drawn["fig6_error.png"].axes[0]
    assert [line.get_label() for line in error.get_lines()] == ["Q-network (n=1)", "PTL + noise (n=2)"]
    assert error.get_title().endswith(Path(model).name)  # the model under the title; no paper reference line
    final = drawn["fig6_error.png"].axes[1]  # both measures: the final-posture error below
    assert final.get_ylabel() == "final-posture error (cm)"
    assert [line.get_label() for line in final.get_lines()] == ["Q-network (n=1)", "PTL + noise (n=2)"]
    excitation, force = drawn["fig8_excitation_force.png"].axes
    assert "runp0" in excitation.get_title()  # the showcase: the first PTL-with-noise run
    for ax in (excitation, force):
        assert [line.get_label() for line in ax.get_lines()] == [m.replace("_", " ") for m in muscles]
    angles = drawn["fig9_postures.png"].axes[1]
    assert [line.get_label() for line in angles.get_lines()][2::3] == [
        f"θ{j + 1} {n}, learned" for j, n in enumerate(joints)]


def test_figure_curves_are_the_groups_methods_with_the_paper_groups_labels_and_colours():
    from types import SimpleNamespace

    from ptl_mj.viz import figures

    def group(method):
        return [SimpleNamespace(method=method)]

    paper = {"ptl_noise": group("ptl_noise"), "qnet": group("qnet"), "p2p_stable": group("ptl_noise"),
             "ppo": group("ppo"), "arm26_tuned_dqn": group("dqn")}
    assert [(c.name, c.label, c.color) for c in figures.method_curves(paper)] == [
        ("qnet", "Q-network", "tab:gray"), ("ptl_noise", "PTL + noise", "tab:red"), ("ppo", "PPO", "tab:olive"),
        ("arm26_tuned_dqn", "DQN", "tab:brown")]  # every baseline algorithm gets a curve
    variants = figures.method_curves({"ptl_noise_b": group("ptl_noise"), "ptl_noise_a": group("ptl_noise")})
    assert [c.label for c in variants] == ["PTL + noise (ptl_noise_a)", "PTL + noise (ptl_noise_b)"]
    assert len({c.color for c in variants}) == 2


# -- the source: nothing above the model layer knows the paper arm's muscles or their count

PACKAGE = ROOT / "ptl_mj"
MODEL_LAYER = {"physics/names.py", "physics/arm.py"}  # the paper arm's names and its eq. 9 geometry
# modules whose literal 8s are not counts:
NOT_COUNTS = {"gym/vec.py"}  # its 8s are numpy's 8-way pairwise summation, mirrored bit for bit


def _sources():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel not in MODEL_LAYER:
            yield rel, path


def _code_strings(tree):
    """String constants that are not docstrings."""
    import ast

    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docstrings.add(id(first.value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            yield node


def test_no_code_names_a_muscle_of_a_bundled_model():
    import ast

    muscles = set()
    for model in ("arm", "arm26"):
        physics = load_physics(model)
        try:
            muscles |= set(physics.muscle_names())
        finally:
            physics.free()
    found = []
    for rel, path in _sources():
        for node in _code_strings(ast.parse(path.read_text())):
            found += [f"{rel}:{node.lineno}: {name}" for name in muscles
                      if re.search(rf"\b{re.escape(name)}\b", node.value)]
    assert not found, "muscle names outside the model files:\n" + "\n".join(found)


def test_no_code_sizes_an_array_by_the_paper_arms_counts():
    """No literal 4 (muscles), 8 (outputs) or 2 (joints) as an array size, shape or loop count."""
    import ast

    makers = {"zeros", "ones", "empty", "full", "repeat", "resize"}
    found = []
    for rel, path in _sources():
        if rel in NOT_COUNTS:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "attr", getattr(node.func, "id", ""))
            args = node.args[:1] if name in makers | {"reshape"} else node.args if name == "range" else []
            for arg in args:
                values = arg.elts if isinstance(arg, ast.Tuple) else [arg]
                if any(isinstance(v, ast.Constant) and v.value in (4, 8) for v in values) or \
                        (name == "range" and any(isinstance(v, ast.Constant) and v.value == 2 for v in values)):
                    found.append(f"{rel}:{node.lineno}: {ast.unparse(node)}")
    assert not found, "literal counts:\n" + "\n".join(found)


def test_arm26_gymnasium_env_renders_arm26(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "osmesa"))
    import gymnasium

    import ptl_mj.gym  # noqa: F401

    env = gymnasium.make("ptl_mj/Arm26ReachStable-v0", duration=0.01, render_mode="rgb_array", width=96, height=64)
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (64, 96, 3)
        assert env.unwrapped._view.physics.muscle_names() == env.unwrapped.physics.muscle_names()
    finally:
        env.close()


# -- CMC

@pytest.mark.parametrize("model", ["arm26", str(OWN)])
def test_cmc_tracks_any_models_reach(model):
    from ptl_mj.control import cmc

    extra = {"goal_joint_angles": tuple(OWN_GOAL)} if model == str(OWN) else {}
    env = cmc.make_env("reach_stable", duration=0.3, model=model, **extra)
    try:
        metrics, traj, summary = cmc.run_episode(env, task_name="reach_stable", model=model)
        n = len(env.physics.muscle_names())
        record_episode(env, lambda time_step: np.zeros(n))
        resting = env.task.episode_metrics()["mean_joint_error_rad"]
    finally:
        env.physics.free()
    assert traj["excitation"].shape == (301, n) and traj["model"] == model and summary["steps"] == 300
    assert metrics["mean_joint_error_rad"] < 0.5 * resting  # it follows the reach that the resting arm misses


def test_the_paper_arms_named_coordinates_are_its_models():
    from ptl_mj.physics import names

    physics = load_physics()
    try:
        assert physics.joint_names() == names.COORDINATES and physics.muscle_names() == names.MUSCLES
    finally:
        physics.free()


def test_an_experiment_may_override_arm26s_task_keys(tmp_path):
    from ptl_mj.learn import experiment

    path = tmp_path / "exp.toml"
    path.write_text('[experiment]\nconfigs = ["arm26"]\nseeds = [0]\n\n[experiment.overrides]\n'
                    'iterations = 1\n"task.goal_joint_angles" = [0.3, 0.8]\n')
    exp = experiment.load(path)
    assert exp["overrides"]["task"]["goal_joint_angles"] == [0.3, 0.8]
