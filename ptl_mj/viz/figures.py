"""The paper's figures from saved runs: ``python -m ptl_mj.figures RUN_DIR [RUN_DIR ...] --out DIR``.

A RUN_DIR is a training run (``metrics.csv``, ``config.toml``, ``trajectory.npz``) or a folder
of runs (an experiment's output, e.g. ``results/paper`` or ``results/arm26``). Runs are grouped
by their config's ``name``; a group's method is its config's ``method`` (a ``ptl_mj.baselines``
run's: its algorithm, ``_phased`` with phased targets), never the directory's name. Groups of the
paper's four methods (and of the baselines) make Figs. 6-9, whatever their names (``ptl_noise``,
``arm26_ptl_noise``, ...); ``p2p_stable`` and ``p2p_unstable`` (the paper experiment's single runs)
Figs. 10-11. The runs must be of one model (their configs' ``model``): its muscles and joints, in
its order, are what Figs. 8-11 draw. Written (PNG):

- ``fig6_error.png``: both measures vs iteration, the mean hand error and the final-posture
  error, median and interquartile band over seeds;
- ``fig7_allowed_error.png``: allowed error ē_T (eq. 14) and phase d vs iteration;
- ``fig8_excitation_force.png``: u_i(t) and F_i^T(t) of every muscle, final iteration (first
  PTL-with-noise run);
- ``fig9_postures.png``: arm postures during the final iteration against the precise trajectory,
  and every joint's θ_j(t) against it;
- ``fig10_p2p_stable.png``, ``fig11_p2p_unstable.png``: the point-to-point runs.

``--only 6,7`` draws only the figures named: Figs. 6-7 read the runs' ``metrics.csv`` alone, so
they can be redrawn for committed runs whose ``trajectory.npz`` is not kept.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no global backend to pick, nothing kept open

from ptl_mj import provenance, rundir
from ptl_mj.files import OutputError, atomic_output, atomic_write, parse_toml, read_text
from ptl_mj.learn import config as configs
from ptl_mj.typed_config import model_of
from ptl_mj.physics import model as models
from ptl_mj.physics.arm import load_physics
from ptl_mj.rundir import load_trajectory, read_metrics
from ptl_mj.suite import ptl_arm

METHODS = ("qnet", "qnet_noise", "ptl", "ptl_noise")
BASELINES = ("ppo", "ppo_phased", "sac", "sac_phased", "dqn", "dqn_phased")  # python -m ptl_mj.baselines runs (with noise)
LABELS = {"qnet": "Q-network", "qnet_noise": "Q-network + noise", "ptl": "PTL", "ptl_noise": "PTL + noise",
          "ppo": "PPO", "ppo_phased": "PPO, phased targets", "sac": "SAC", "sac_phased": "SAC, phased targets",
          "dqn": "DQN", "dqn_phased": "DQN, phased targets"}
COLORS = {"qnet": "tab:gray", "qnet_noise": "tab:orange", "ptl": "tab:blue", "ptl_noise": "tab:red",
          "ppo": "tab:olive", "ppo_phased": "tab:green", "sac": "tab:pink", "sac_phased": "tab:purple",
          "dqn": "tab:brown", "dqn_phased": "tab:cyan"}
SINGLE = ("p2p_stable", "p2p_unstable")  # the paper experiment's single runs (Figs. 10-11), by name
PAPER_ARM = "arm"  # the model whose error the paper reports (Fig. 6's reference line)


class Run:
    """One run directory: its config, its ``metrics.csv`` as arrays per column, its trajectory."""

    def __init__(self, path: Path):
        self.path = path
        raw = parse_toml(read_text(path / "config.toml"), str(path / "config.toml"))
        if "baselines" in raw:  # a ptl_mj.baselines run (its own schema): figures need its name, method, model
            self.config = raw
            algo = str(raw["baselines"].get("algo", raw["name"]))  # phased: the name that command gives the run
            self.name, self.method = raw["name"], f"{algo}_phased" if raw.get("task", {}).get("phased") else algo
            self.model = str(model_of(raw))
        else:
            self.config = configs.validate(raw, str(path / "config.toml"), raw.get("name", "config"))
            self.name, self.method, self.model = self.config.name, self.config.method, self.config.model
        rows = read_metrics(path)
        if not rows:
            raise ValueError(f"{path / 'metrics.csv'} has no iterations")
        self.metrics = {k: np.array([r[k] for r in rows]) for k in rows[0]}

    def trajectory(self):
        return load_trajectory(self.path / "trajectory.npz")


def find_runs(paths) -> list[Run]:
    runs = []
    for p in map(Path, paths):
        if (p / "metrics.csv").is_file():
            runs.append(Run(p))
        elif p.is_dir():
            subs = sorted(q for q in p.iterdir() if (q / "metrics.csv").is_file())
            if not subs:
                raise FileNotFoundError(f"{p} holds no run (no metrics.csv in it or its subfolders)")
            runs += [Run(q) for q in subs]
        else:
            raise FileNotFoundError(f"run directory not found: {p}")
    return runs


def _band(ax, runs, key, color, label, scale=1.0):
    n = min(len(r.metrics[key]) for r in runs)
    values = np.array([r.metrics[key][:n] for r in runs]) * scale
    it = runs[0].metrics["iteration"][:n]
    q1, med, q3 = np.percentile(values, [25, 50, 75], axis=0)
    ax.plot(it, med, color=color, label=f"{label} (n={len(runs)})")
    if len(runs) > 1:
        ax.fill_between(it, q1, q3, color=color, alpha=0.25, linewidth=0)


@dataclasses.dataclass(frozen=True)
class Curve:
    """One group of runs in Figs. 6-7: its runs (one config name), method, legend label and colour."""

    name: str
    runs: list
    method: str
    label: str
    color: str


def method_curves(groups: dict) -> list[Curve]:
    """The groups of Figs. 6-9 (those whose method is one of :data:`METHODS` or :data:`BASELINES`,
    but not the single runs :data:`SINGLE`), in the order of the methods, then by name. A method
    that only one group has gets its label and colour; several groups of one method (e.g. the
    variants of ``results/variants``) are told apart by their names and the colour cycle."""
    order = METHODS + BASELINES
    chosen = sorted(((name, runs) for name, runs in groups.items()
                     if name not in SINGLE and runs[0].method in order),
                    key=lambda item: (order.index(item[1][0].method), item[0]))
    shared = {m for m in order if sum(runs[0].method == m for _, runs in chosen) > 1}
    curves = []
    for k, (name, runs) in enumerate(chosen):
        m = runs[0].method
        curves.append(Curve(name, runs, m, f"{LABELS[m]} ({name})" if m in shared else LABELS[m],
                            f"C{k % 10}" if m in shared else COLORS[m]))
    return curves


def _model_title(title: str, model: str) -> str:
    """A figure's title; for a model other than the paper arm, the model on a second line."""
    return title if model == PAPER_ARM else f"{title}\n{Path(model).name}"


def fig_error(curves, out, model=PAPER_ARM):
    """Fig. 6 with both measures: the mean hand error over each iteration (above) and the
    final-posture error, the hand's distance from the goal at t = T (below)."""
    fig, (ax, ax_final) = _figure(2, 1, figsize=(7, 7), sharex=True)
    for c in curves:
        _band(ax, c.runs, "mean_hand_error_cm", c.color, c.label)
        _band(ax_final, c.runs, "final_hand_error_cm", c.color, c.label)
    if model == PAPER_ARM:  # the paper's number is its own arm's
        ax.axhline(0.746, color="k", lw=0.8, ls=":", label="paper, PTL + noise (0.746 cm)")
    ax.set(yscale="log", ylabel="mean hand error (cm)",
           title=_model_title("Fig. 6: error against the precise trajectory (median, IQR over seeds)", model))
    ax_final.set(yscale="log", xlabel="iteration", ylabel="final-posture error (cm)")
    ax.legend(fontsize=8)
    for a in (ax, ax_final):
        a.grid(alpha=0.3, which="both")
    return _save(fig, out / "fig6_error.png")


def fig_allowed(curves, out, model=PAPER_ARM):
    fig, (ax1, ax2) = _figure(2, 1, figsize=(7, 6), sharex=True)
    for c in curves:
        _band(ax1, c.runs, "allowed_error", c.color, c.label)
        _band(ax2, c.runs, "d", c.color, c.label)
    ax1.set(ylabel="allowed error ē_T (rad)",
            title=_model_title("Fig. 7: allowed error and phase (median, IQR over seeds)", model))
    ax2.set(yscale="log", xlabel="iteration", ylabel="phase d (steps)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    return _save(fig, out / "fig7_allowed_error.png")


def fig_excitation(run: Run, out, muscles):
    """Fig. 8: one line per muscle, ``muscles`` the model's muscle names (in its order)."""
    traj = run.trajectory()
    t = traj["t"]
    fig, (ax1, ax2) = _figure(2, 1, figsize=(7, 6), sharex=True)
    for i, label in enumerate(m.replace("_", " ") for m in muscles):
        ax1.plot(t[1:], traj["excitation"][1:, i], lw=0.6, label=label)
        ax2.plot(t, traj["tendon_force"][:, i], lw=0.8, label=label)
    ax1.set(ylabel="excitation u (1)", ylim=(0, 1),
            title=f"Fig. 8: final iteration of {run.path.name} (d = {traj['d']})")
    ax2.set(xlabel="time (s)", ylabel="tendon force F^T (N)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2 if len(muscles) <= 4 else 3)
    return _save(fig, out / "fig8_excitation_force.png")


def _arm_points(physics, theta):
    """The arm's chain (its joints' anchors, then the hand; the paper arm: shoulder, elbow and hand)
    in the x-z plane, m, at ``theta``."""
    points = physics.kinematics.points(theta)
    return points if points.shape[1] == 2 else points[:, [0, 2]]


def _xz(hand):
    """Hand positions in the x-z plane (the paper arm's are already (x, z))."""
    return hand if hand.shape[-1] == 2 else hand[..., [0, 2]]


def fig_motion(physics, run: Run, path, title):
    traj = run.trajectory()
    t, theta, precise = traj["t"], traj["theta"], traj["theta_precise"]
    fig, (ax1, ax2) = _figure(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1, 1.3]})
    for k, idx in enumerate(np.linspace(0, len(t) - 1, 6).astype(int)):
        shade = 0.25 + 0.75 * k / 5
        p, q = _arm_points(physics, theta[idx]), _arm_points(physics, precise[idx])
        ax1.plot(q[:, 0], q[:, 1], "-", color="tab:green", alpha=0.5, lw=3, label="precise" if k == 0 else None)
        ax1.plot(p[:, 0], p[:, 1], "o-", color=(0.8 * (1 - shade), 0.1, 0.6 * shade),
                 lw=1.5, ms=3, label="learned" if k == 0 else None)
        ax1.annotate(f"{t[idx]:.0f} s", p[-1], fontsize=7, xytext=(3, -8), textcoords="offset points")
    hand, ref = physics.hand_at(theta), physics.hand_at(precise)
    ax1.plot(_xz(ref)[:, 0], _xz(ref)[:, 1], color="tab:green", lw=0.8, ls="--")
    ax1.plot(_xz(hand)[:, 0], _xz(hand)[:, 1], color="k", lw=0.6)
    ax1.set(aspect="equal", xlabel="x (m)", ylabel="z (m)", title="postures (every 2 s) and hand path")
    ax1.legend(fontsize=8, loc="lower left")
    ax1.grid(alpha=0.3)
    names = [f"θ{j + 1} {n}" for j, n in enumerate(physics.joint_names())]  # the paper arm: shoulder, elbow
    for j, name in enumerate(names):
        c = f"C{j}" if len(names) > 2 else ("tab:blue", "tab:red")[j]
        ax2.plot(t, precise[:, j], color=c, ls="--", lw=1, label=f"{name}, precise")
        ax2.plot(t, traj["theta_target"][:, j], color=c, ls=":", lw=0.8, label=f"{name}, target (d = {traj['d']})")
        ax2.plot(t, theta[:, j], color=c, lw=1.2, label=f"{name}, learned")
    error = np.linalg.norm(hand - ref, axis=1)[1:].mean() * 100
    ax2.set(xlabel="time (s)", ylabel="joint angle (rad)", title=f"joint angles (mean hand error {error:.2f} cm)")
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def _figure(*grid, figsize, **kwargs):
    """A matplotlib ``Figure`` (no pyplot) and its axes, as ``plt.subplots`` would give them."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kwargs)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    with atomic_output(path, (".png",)) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return path


FIGURES = (6, 7, 8, 9, 10, 11)  # the figure numbers drawn, Figs. 6-7 from the metrics alone


def make_figures(paths, out, only=FIGURES) -> list[Path]:
    """Draw the figures numbered in ``only`` (:data:`FIGURES`) from the runs in ``paths`` into ``out``,
    and ``PROVENANCE.md`` beside them; the paths written."""
    out = Path(out)
    runs = find_runs(paths)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"cannot write to --out {out}: {err.strerror or err}") from None
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.name, []).append(r)
    physics = _physics_of(runs)  # the arm's geometry, for postures and hand paths
    try:
        written = _figures(physics, groups, out, set(only))
    finally:
        physics.free()
    return written + [write_provenance(runs, out / PROVENANCE)]


def _physics_of(runs):
    """The physics of the runs' model (their configs' ``model``; a baselines run written before the
    model moved to the top has it in ``[task]``; the paper arm's if none); runs of different models are an error."""
    found = sorted({r.model for r in runs})
    if len(found) > 1:
        raise ValueError(f"the runs are of different models ({', '.join(found)}): make figures per model")
    if found[0] == PAPER_ARM:
        return load_physics(cls=ptl_arm.Physics)
    return models.load_physics(found[0], cls=ptl_arm.ModelPhysics)


PROVENANCE = "PROVENANCE.md"


def write_provenance(runs, path: Path) -> Path:
    """``path``: what produced the runs behind the figures (:mod:`ptl_mj.provenance`), one line per
    distinct build, with the runs it made."""
    lines = ["# What produced these figures", "",
             provenance.builds((r.path.name, rundir.read_provenance(r.path)) for r in runs)]
    atomic_write(path, "\n".join(lines) + "\n")
    return path


def _figures(physics, groups, out, only: set) -> list[Path]:
    written = []
    curves = method_curves(groups)
    if curves:
        model = curves[0].runs[0].model
        written += [fig(curves, out, model) for n, fig in ((6, fig_error), (7, fig_allowed)) if n in only]
        showcase = next(c.runs[0] for m in ("ptl_noise", "ptl", "qnet_noise", "qnet") + BASELINES[::-1]
                        for c in curves if c.method == m)
        if 8 in only:
            written.append(fig_excitation(showcase, out, physics.muscle_names()))
        if 9 in only:
            written.append(fig_motion(physics, showcase, out / "fig9_postures.png",
                                      f"Fig. 9: final iteration of {showcase.path.name}"))
    for name, fig_no in zip(SINGLE, (10, 11)):
        if name in groups and fig_no in only:
            written.append(fig_motion(physics, groups[name][0], out / f"fig{fig_no}_{name}.png",
                                      f"Fig. {fig_no}: point-to-point from the "
                                      f"{name.split('_')[1]} start ({groups[name][0].path.name})"))
    if not written:
        found = ", ".join(f"{name} ({runs[0].method})" for name, runs in sorted(groups.items()))
        raise ValueError(f"no run's method is one of {', '.join(METHODS + BASELINES)}, and none is "
                         f"{' or '.join(SINGLE)}: found {found}")
    return written


def _figure_numbers(text: str) -> tuple[int, ...]:
    """``--only``'s value: figure numbers among :data:`FIGURES`, comma-separated."""
    try:
        numbers = tuple(int(n) for n in text.split(","))
    except ValueError:
        numbers = ()
    if not numbers or not set(numbers) <= set(FIGURES):
        raise argparse.ArgumentTypeError(f"{text!r}: give figure numbers among {', '.join(map(str, FIGURES))}, "
                                         f"comma-separated")
    return numbers


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.figures", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="run directories or folders of runs")
    parser.add_argument("--out", required=True, type=Path, help="folder for the PNGs")
    parser.add_argument("--only", type=_figure_numbers, default=FIGURES, metavar="N,N",
                        help="the figures to draw, e.g. 6,7 (those that need no trajectory; default all)")
    args = parser.parse_args(argv)
    try:
        for path in make_figures(args.runs, args.out, args.only):
            print(path)
    except (FileNotFoundError, ValueError, OutputError) as err:  # bad input: a run, a file, --out
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # the machine: a full disk
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
