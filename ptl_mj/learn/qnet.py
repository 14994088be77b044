"""The improved Q-network (paper §3.1.2-3.1.3): an MLP with 2N sigmoid outputs for N muscles (the
paper arm: 8), the preference layer (eq. 18) and the online semi-gradient TD update (eq. 22).

Output unit 2i is Q_{i,1} ("increase" muscle i), unit 2i + 1 is Q_{i,2} ("decrease"), matching
the (N, 2) evaluation of :mod:`ptl_mj.suite.evaluation`.

The parameters live in a torch module (:class:`QNetwork`), which defines the model, saves and
loads it, and computes the reference update with autograd (:func:`td_update`). The learner's
per-step update runs through :class:`OnlineUpdate`, a compiled (Numba) twin that reads and
writes the *same* parameter storage: one contiguous float64 buffer (``QNetwork.flat``) laid out
for the machine, each layer's weights input-major (W^T, so the forward pass and the update run
along contiguous rows that vectorise) followed by its biases; a network this small spends its time
in torch's dispatch, so the compiled kernel is much faster (measured: docs/performance.md). The kernel keeps the reference's order of operations
in every sum (no fastmath, no reassociation), so the compiled update is bit for bit the one the
paper results were produced with (``tests/test_results.py``); tests hold it equal to torch
autograd to ~1e-12 (float64).
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import torch

ACTIVATIONS = ("tanh", "relu", "sigmoid")
KINDS = ("improved", "conventional")
ACTIONS_PER_MUSCLE = 2  # increase, decrease: outputs 2i and 2i + 1  # the paper's Q-network (eq. 18, 22), or the one it improves on (§3.1.2)


@dataclasses.dataclass(frozen=True)
class QNetConfig:
    """hidden: hidden layer widths; activation: one of :data:`ACTIVATIONS`; lr: η; gamma: γ;
    u_max, u_min: the preference layer's bounds (eq. 18), 0 ≤ u_min < u_max ≤ 1; inputs: the
    state size (4M or 5M for M joints); outputs: 2N for N muscles; init_scale: the output layer's initial weights are scaled by this.

    kind: ``"improved"`` (the default: every output learns its own evaluation, eq. 22, and the
    excitation is the preference layer's, eq. 18) or ``"conventional"``, the Q-network §3.1.2
    improves on ("the traditional Q-learning … each muscle has two actions, increasing and
    decreasing the excitation", an open reading of methods 1-2, docs/method.md#readings): per muscle the action
    with the larger Q (ε-greedy with probability ``epsilon``) changes the excitation by ±``step``,
    and only the taken action's Q learns, towards E + γ·max_a Q(s', a) (Q-learning). ``step`` and
    ``epsilon`` are unused by the improved network."""

    inputs: int = 8
    hidden: tuple[int, ...] = (32, 32)
    activation: str = "tanh"
    lr: float = 0.2
    gamma: float = 0.99  # a 100-step (0.1 s) horizon
    u_max: float = 0.6  # with u_min = 0 the excitation at zero error is 0.3 (eq. 18, Q_{i,1} = Q_{i,2})
    u_min: float = 0.0
    init_scale: float = 0.1
    kind: str = "improved"
    step: float = 0.01  # conventional: excitation change per 1 ms step (full range in 0.1 s)
    epsilon: float = 0.05  # conventional: probability of a random action, per muscle and step
    outputs: int = 8  # 2N: the paper arm's 4 muscles unless the model says otherwise

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))
        if not (isinstance(self.inputs, int) and self.inputs > 0):
            raise ValueError(f"qnet inputs must be a positive integer, got {self.inputs!r}")
        if not (isinstance(self.outputs, int) and self.outputs > 0 and self.outputs % 2 == 0):
            raise ValueError(f"qnet outputs must be a positive even integer (2 per muscle), got {self.outputs!r}")
        if not self.hidden or not all(isinstance(h, int) and h > 0 for h in self.hidden):
            raise ValueError(f"qnet hidden must be a non-empty list of positive integers, got {self.hidden!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"qnet activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        for name, lo, hi in (("lr", 0, math.inf), ("gamma", 0, 1)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo < value < hi):
                raise ValueError(f"qnet {name} must lie in ({lo}, {hi}), got {value!r}")
        if not (0 <= self.u_min < self.u_max <= 1):
            raise ValueError(f"qnet needs 0 <= u_min < u_max <= 1, got u_min={self.u_min}, u_max={self.u_max}")
        if not (isinstance(self.init_scale, (int, float)) and self.init_scale > 0):
            raise ValueError(f"qnet init_scale must be > 0, got {self.init_scale!r}")
        if self.kind not in KINDS:
            raise ValueError(f"qnet kind must be one of {', '.join(map(repr, KINDS))}, got {self.kind!r}")
        if not (isinstance(self.step, (int, float)) and 0 < self.step <= 1):
            raise ValueError(f"qnet step must lie in (0, 1], got {self.step!r}")
        if not (isinstance(self.epsilon, (int, float)) and 0 <= self.epsilon < 1):
            raise ValueError(f"qnet epsilon must lie in [0, 1), got {self.epsilon!r}")


# -- the parameter and work buffers' layout (shared by the module and the compiled twin)

N_IN, N_OUT, W_AT, B_AT, X_AT, D_AT = range(6)  # the columns of a layout row


def layout(sizes) -> np.ndarray:
    """Where each layer lives, one row per layer (int64): (n_in, n_out, offset of W^T and of b in
    the parameter buffer, offset of the layer's input and of its δ in the work buffer). The work
    buffer holds every layer's input, then the output, then every δ: ``work_size(layout)`` floats."""
    rows, at, x_at = [], 0, 0
    d_at = sum(sizes)
    for n_in, n_out in zip(sizes[:-1], sizes[1:]):
        rows.append((n_in, n_out, at, at + n_in * n_out, x_at, d_at))
        at += n_in * n_out + n_out
        x_at += n_in
        d_at += n_out
    return np.array(rows, dtype=np.int64)


def work_size(lay: np.ndarray) -> int:
    """Floats in the work buffer of ``lay``: every layer's input, the output, every δ, then the TD
    target (as many as outputs)."""
    return int(lay[-1, D_AT] + 2 * lay[-1, N_OUT])



class QNetwork(torch.nn.Module):
    """MLP: inputs → hidden (activation) → 2N sigmoid units. float64 throughout.

    Every parameter is a view of ``flat`` (laid out by :func:`layout`): ``load_state_dict`` copies
    into it, so the compiled update sees a loaded checkpoint; casting or moving the module
    (``.to``, ``.float``) would give it new storage that the compiled update does not see."""

    def __init__(self, config: QNetConfig, seed: int = 0):
        super().__init__()
        self.config = config
        gen = torch.Generator().manual_seed(int(seed))
        sizes = (config.inputs, *config.hidden, config.outputs)
        self.layers = torch.nn.ModuleList()
        for k, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            layer = torch.nn.Linear(n_in, n_out, dtype=torch.float64)
            bound = 1.0 / math.sqrt(n_in)  # torch's default uniform init, drawn from our generator
            with torch.no_grad():
                layer.weight.uniform_(-bound, bound, generator=gen)
                layer.bias.uniform_(-bound, bound, generator=gen)
                if k == len(sizes) - 2:
                    layer.weight.mul_(config.init_scale)
                    layer.bias.zero_()
            self.layers.append(layer)
        self._act = {"tanh": torch.tanh, "relu": torch.relu, "sigmoid": torch.sigmoid}[config.activation]
        # one contiguous buffer: per layer W^T (n_in, n_out) row-major, then b; the parameters are views
        self.layout = layout(sizes)
        self.flat = torch.zeros(int(self.layout[-1, B_AT] + self.layout[-1, N_OUT]), dtype=torch.float64)
        for layer, (n_in, n_out, w_at, b_at, _, _) in zip(self.layers, self.layout):
            w_t = self.flat[w_at:w_at + n_in * n_out].view(n_in, n_out)
            b = self.flat[b_at:b_at + n_out]
            w_t.copy_(layer.weight.detach().T)
            b.copy_(layer.bias.detach())
            layer.weight = torch.nn.Parameter(w_t.T)  # (n_out, n_in), torch's shape, sharing the buffer
            layer.bias = torch.nn.Parameter(b)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        x = state
        for layer in self.layers[:-1]:
            x = self._act(layer(x))
        return torch.sigmoid(self.layers[-1](x))


def preference(q, u_max: float = 1.0, u_min: float = 0.0):
    """Eq. 18: u_i = (Q_{i,1}·u_max + Q_{i,2}·u_min)/(Q_{i,1} + Q_{i,2}), q of shape (..., 2N)."""
    q = np.asarray(q)
    inc, dec = q[..., 0::2], q[..., 1::2]
    return (inc * u_max + dec * u_min) / (inc + dec)


def td_update(net: QNetwork, state, next_state, evaluation, lr: float | None = None) -> tuple[float, np.ndarray]:
    """Reference eq. 22 with autograd: one SGD step on ½Σ(E + γ·Q(s')·detached − Q(s))².

    Returns (loss before the step, Q(s') before the step)."""
    cfg = net.config
    s = torch.as_tensor(np.asarray(state, float))
    s1 = torch.as_tensor(np.asarray(next_state, float))
    e = torch.as_tensor(np.asarray(evaluation, float).reshape(-1))
    with torch.no_grad():
        q_next = net(s1)
    target = e + cfg.gamma * q_next
    loss = 0.5 * ((target - net(s)) ** 2).sum()
    net.zero_grad()
    loss.backward()
    with torch.no_grad():
        for p in net.parameters():
            p -= (cfg.lr if lr is None else lr) * p.grad
    return float(loss.detach()), q_next.numpy().copy()


# -- the compiled twin

_ACT_CODE = {"tanh": 0, "relu": 1, "sigmoid": 2}

@numba.njit(cache=True, inline="always")
def _act(x, code):
    if code == 0:
        return math.tanh(x)
    if code == 1:
        return x if x > 0.0 else 0.0
    return 1.0 / (1.0 + math.exp(-x))


@numba.njit(cache=True, inline="always")
def _act_grad(y, code):  # derivative in terms of the output y
    if code == 0:
        return 1.0 - y * y
    if code == 1:
        return 1.0 if y > 0.0 else 0.0
    return y * (1.0 - y)


# The kernels index the two flat buffers with unsigned integers computed from the layout: no
# negative-index wraparound and no array views (whose reference counts are atomic operations),
# so LLVM vectorises the inner loops, which run along contiguous rows of W^T.
_U = np.uint64


@numba.njit(cache=True, nogil=True)
def forward(params, lay, state, work, code):
    """Q(state) into the work buffer (every layer's input and the output, see :func:`layout`); the
    last layer is sigmoid. Each unit sums b_i + Σ_j w_ij·x_j in the order j = 0, 1, …, as the
    reference did, for all i at once along the row j of W^T."""
    n = lay.shape[0]
    x0 = _U(lay[0, X_AT])
    for j in range(state.shape[0]):
        work[x0 + _U(j)] = state[j]
    for k in range(n):
        n_in, n_out = _U(lay[k, N_IN]), _U(lay[k, N_OUT])
        w_at, b_at, x_at = _U(lay[k, W_AT]), _U(lay[k, B_AT]), _U(lay[k, X_AT])
        y_at = x_at + n_in
        for i in range(n_out):
            work[y_at + i] = params[b_at + i]
        for j in range(n_in):
            xj, row = work[x_at + j], w_at + j * n_out
            for i in range(n_out):
                work[y_at + i] += params[row + i] * xj
        if k == n - 1:
            for i in range(n_out):
                work[y_at + i] = 1.0 / (1.0 + math.exp(-work[y_at + i]))
        else:
            for i in range(n_out):
                work[y_at + i] = _act(work[y_at + i], code)


@numba.njit(cache=True, nogil=True)
def backward_update(params, lay, work, lr, code):
    """One SGD step of eq. 22 on the activations :func:`forward` left in ``work``, towards the TD
    target E + γ·Q(s') in its slot after the δs (see :func:`work_size`); returns the loss
    ½Σ(Q − target)². Fused: one pass over each layer's W^T, top layer first; row j gives δ_j of
    the layer below (with the weights before the step, summed in the order i = 0, 1, …) and is
    then updated, w_ij −= η·δ_i·x_j."""
    n = lay.shape[0]
    n_q, q_at, top = _U(lay[n - 1, N_OUT]), _U(lay[n - 1, X_AT] + lay[n - 1, N_IN]), _U(lay[n - 1, D_AT])
    target = top + n_q
    loss = 0.0
    for i in range(n_q):
        q = work[q_at + i]
        diff = q - work[target + i]
        loss += 0.5 * diff * diff
        work[top + i] = diff * q * (1.0 - q)
    for k in range(n - 1, -1, -1):
        n_in, n_out = _U(lay[k, N_IN]), _U(lay[k, N_OUT])
        w_at, b_at, x_at, g_at = _U(lay[k, W_AT]), _U(lay[k, B_AT]), _U(lay[k, X_AT]), _U(lay[k, D_AT])
        below = _U(lay[k - 1, D_AT]) if k > 0 else _U(0)
        for i in range(n_out):
            params[b_at + i] -= lr * work[g_at + i]
        for j in range(n_in):
            xj, row = work[x_at + j], w_at + j * n_out
            if k > 0:
                acc = 0.0
                for i in range(n_out):
                    acc += params[row + i] * work[g_at + i]
                work[below + j] = acc * _act_grad(xj, code)
            for i in range(n_out):
                params[row + i] -= lr * work[g_at + i] * xj
    return loss


@numba.njit(cache=True, nogil=True)
def forward_pair(params, lay, state, next_state, work, code, q_next):
    """Q(s') into ``q_next``, then Q(s) left in ``work`` for the update; returns (where Q(s) is in
    ``work``, where the TD targets go: past the last δ, see :func:`work_size`)."""
    n = lay.shape[0]
    n_q, q_at = lay[n - 1, N_OUT], lay[n - 1, X_AT] + lay[n - 1, N_IN]
    forward(params, lay, next_state, work, code)
    for i in range(n_q):
        q_next[i] = work[q_at + i]
    forward(params, lay, state, work, code)
    return q_at, lay[n - 1, D_AT] + n_q


@numba.njit(cache=True, nogil=True)
def td_step(params, lay, state, next_state, evaluation, gamma, lr, code, work, q_next):
    """Eq. 22 in place: Q(s') into ``q_next``, then one SGD step on ½Σ(E + γ·Q(s') − Q(s))²;
    returns the loss. No allocation: ``work`` (see :func:`layout`) and ``q_next`` are reused."""
    _, target = forward_pair(params, lay, state, next_state, work, code, q_next)
    for i in range(q_next.shape[0]):
        work[target + i] = evaluation[i] + gamma * q_next[i]
    return backward_update(params, lay, work, lr, code)


@numba.njit(cache=True, nogil=True)
def conventional_td_step(params, lay, state, next_state, evaluation, chosen, gamma, lr, code, work, q_next):
    """Q-learning on the taken actions (``chosen[i]`` 0: increase, 1: decrease muscle i): Q(s') into
    ``q_next``, then one SGD step on ½Σ_i(E_{i,a_i} + γ·max_a Q_{i,a}(s') − Q_{i,a_i}(s))²; the untaken
    actions' targets are their own Q(s), so they get no gradient. Returns the loss."""
    q_at, target = forward_pair(params, lay, state, next_state, work, code, q_next)
    for m in range(q_next.shape[0] // 2):
        best = max(q_next[2 * m], q_next[2 * m + 1])
        for a in range(ACTIONS_PER_MUSCLE):
            i = 2 * m + a
            work[target + i] = evaluation[i] + gamma * best if chosen[m] == a else work[q_at + i]
    return backward_update(params, lay, work, lr, code)


@numba.njit(cache=True, nogil=True)
def choose(q, explore, epsilon, chosen):
    """ε-greedy per muscle: with ``explore[i]`` uniform in [0, 1), a random action when it is below ε
    (increase below ε/2, else decrease), else the action with the larger Q (ties: increase)."""
    for m in range(chosen.shape[0]):
        if explore[m] < epsilon:
            chosen[m] = 0 if explore[m] < 0.5 * epsilon else 1
        else:
            chosen[m] = 0 if q[2 * m] >= q[2 * m + 1] else 1


@numba.njit(cache=True, nogil=True)
def increment(u, chosen, step):
    """The conventional network's excitation: u_i ± step, clipped to [0, 1]."""
    for m in range(u.shape[0]):
        u[m] = min(max(u[m] + (step if chosen[m] == 0 else -step), 0.0), 1.0)


@numba.njit(cache=True, nogil=True)
def forward_each(params, lay, states, work, code):
    """:func:`forward` on each row of ``states`` (for timing: only the last Q stays in ``work``)."""
    for t in range(states.shape[0]):
        forward(params, lay, states[t], work, code)


@numba.njit(cache=True, nogil=True)
def td_steps(params, lay, states, evaluation, gamma, lr, code, work, q_next):
    """:func:`td_step` along ``states`` (s_t, s_{t+1}) with a fixed evaluation; returns Σ loss."""
    total = 0.0
    for t in range(states.shape[0] - 1):
        total += td_step(params, lay, states[t], states[t + 1], evaluation, gamma, lr, code, work, q_next)
    return total


class OnlineUpdate:
    """Eq. 22 per time step on ``net``'s own parameters (``net.flat`` as a numpy view)."""

    def __init__(self, net: QNetwork):
        cfg = net.config
        self.net, self.gamma, self.lr, self.code = net, float(cfg.gamma), float(cfg.lr), _ACT_CODE[cfg.activation]
        self.u_max, self.u_min = float(cfg.u_max), float(cfg.u_min)
        self.conventional = cfg.kind == "conventional"
        self.step_size, self.epsilon = float(cfg.step), float(cfg.epsilon)
        self.outputs = int(cfg.outputs)
        self.chosen = np.zeros(self.outputs // 2, np.int64)  # conventional: the actions taken in the last step
        self.params = net.flat.numpy()  # shares the torch storage: the kernel's steps are the module's
        self.layout = net.layout
        self.work = np.zeros(work_size(self.layout))
        self.q_next = np.zeros(self.outputs)
        self._q_at = int(self.layout[-1, X_AT] + self.layout[-1, N_IN])

    def q(self, state) -> np.ndarray:
        """Q(s), shape (2N,)."""
        forward(self.params, self.layout, np.asarray(state, float), self.work, self.code)
        return self.work[self._q_at:self._q_at + self.outputs].copy()

    def step(self, state, next_state, evaluation) -> float:
        """One TD step on (s, E, s'); afterwards ``self.q_next`` holds Q(s') from before it."""
        return td_step(self.params, self.layout, np.asarray(state, float), np.asarray(next_state, float),
                       np.asarray(evaluation, float).reshape(-1), self.gamma, self.lr, self.code, self.work,
                       self.q_next)

    def excitation(self, q) -> np.ndarray:
        """Eq. 18 on ``q``."""
        return preference(q, self.u_max, self.u_min)

    def conventional_step(self, state, next_state, evaluation) -> float:
        """:func:`conventional_td_step` on the actions in ``self.chosen``."""
        return conventional_td_step(self.params, self.layout, np.asarray(state, float),
                                    np.asarray(next_state, float), np.asarray(evaluation, float).reshape(-1),
                                    self.chosen, self.gamma, self.lr, self.code, self.work, self.q_next)

    def act(self, q, u, explore) -> np.ndarray:
        """Conventional: choose ε-greedy actions from ``q`` (into ``self.chosen``) and return u ± step."""
        choose(np.asarray(q, float), np.asarray(explore, float), self.epsilon, self.chosen)
        u = np.array(u, float)
        increment(u, self.chosen, self.step_size)
        return u
