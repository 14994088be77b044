"""The improved Q-network (paper §3.1.2-3.1.3): an MLP with 2n = 8 sigmoid outputs, the
preference layer (eq. 18) and the online semi-gradient TD update (eq. 22).

Output unit 2i is Q_{i,1} ("increase" muscle i), unit 2i + 1 is Q_{i,2} ("decrease"), matching
the (4, 2) evaluation of :mod:`ptl_mj.suite.evaluation`.

The parameters live in a torch module (:class:`QNetwork`), which defines the model, saves and
loads it, and computes the reference update with autograd (:func:`td_update`). The learner's
per-step update runs through :class:`OnlineUpdate`, a compiled (Numba) twin that reads and
writes the *same* parameter storage through numpy views: torch spends ~100 µs per step on
dispatch overhead for a network this small, the compiled kernel a few µs. Tests hold the two
equal to ~1e-12 (float64) on the same transitions.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import torch
from numba import typed

ACTIVATIONS = ("tanh", "relu", "sigmoid")


@dataclasses.dataclass(frozen=True)
class QNetConfig:
    """hidden: hidden layer widths; activation: one of :data:`ACTIVATIONS`; lr: η; gamma: γ;
    u_max, u_min: the preference layer's bounds (eq. 18), 0 ≤ u_min < u_max ≤ 1; inputs: the
    state size; init_scale: the output layer's initial weights are scaled by this."""

    inputs: int = 8
    hidden: tuple[int, ...] = (32, 32)
    activation: str = "tanh"
    lr: float = 0.2
    gamma: float = 0.99  # a 100-step (0.1 s) horizon: 0.9 and 0.97 tracked worse on 2 s reaches
    u_max: float = 0.6  # with u_min = 0 the excitation at zero error is 0.3 (eq. 18, Q_{i,1} = Q_{i,2})
    u_min: float = 0.0
    init_scale: float = 0.1

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))
        if not (isinstance(self.inputs, int) and self.inputs > 0):
            raise ValueError(f"qnet inputs must be a positive integer, got {self.inputs!r}")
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


class QNetwork(torch.nn.Module):
    """MLP: inputs → hidden (activation) → 8 sigmoid units. float64 throughout."""

    def __init__(self, config: QNetConfig, seed: int = 0):
        super().__init__()
        self.config = config
        gen = torch.Generator().manual_seed(int(seed))
        sizes = (config.inputs, *config.hidden, 8)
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

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        x = state
        for layer in self.layers[:-1]:
            x = self._act(layer(x))
        return torch.sigmoid(self.layers[-1](x))


def preference(q, u_max: float = 1.0, u_min: float = 0.0):
    """Eq. 18: u_i = (Q_{i,1}·u_max + Q_{i,2}·u_min)/(Q_{i,1} + Q_{i,2}), q of shape (..., 8)."""
    q = np.asarray(q)
    inc, dec = q[..., 0::2], q[..., 1::2]
    return (inc * u_max + dec * u_min) / (inc + dec)


def td_update(net: QNetwork, state, next_state, evaluation, lr: float | None = None) -> tuple[float, np.ndarray]:
    """Reference eq. 22 with autograd: one SGD step on ½Σ(E + γ·Q(s')·detached − Q(s))².

    Returns (loss before the step, Q(s') before the step)."""
    cfg = net.config
    s = torch.as_tensor(np.asarray(state, float))
    s1 = torch.as_tensor(np.asarray(next_state, float))
    e = torch.as_tensor(np.asarray(evaluation, float).reshape(8))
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


@numba.njit(cache=True)
def _forward(weights, biases, state, outs, code):
    """Layer outputs into ``outs`` (outs[0] = state); the last layer is sigmoid."""
    outs[0][:] = state
    n = len(weights)
    for k in range(n):
        w, b, x, y = weights[k], biases[k], outs[k], outs[k + 1]
        for i in range(w.shape[0]):
            z = b[i]
            for j in range(w.shape[1]):
                z += w[i, j] * x[j]
            y[i] = 1.0 / (1.0 + math.exp(-z)) if k == n - 1 else _act(z, code)


@numba.njit(cache=True)
def td_step(weights, biases, state, next_state, evaluation, gamma, lr, code, outs, deltas, q_next):
    """Eq. 22 in place: Q(s') into ``q_next``, then one SGD step; returns the loss."""
    _forward(weights, biases, next_state, outs, code)
    n = len(weights)
    q_next[:] = outs[n]
    _forward(weights, biases, state, outs, code)
    q = outs[n]
    loss = 0.0
    top = deltas[n - 1]
    for i in range(q.shape[0]):
        diff = q[i] - (evaluation[i] + gamma * q_next[i])
        loss += 0.5 * diff * diff
        top[i] = diff * q[i] * (1.0 - q[i])
    for k in range(n - 1, -1, -1):  # backpropagate, then update layer k
        w, b, x, g = weights[k], biases[k], outs[k], deltas[k]
        if k > 0:
            below = deltas[k - 1]
            for j in range(w.shape[1]):
                acc = 0.0
                for i in range(w.shape[0]):
                    acc += w[i, j] * g[i]
                below[j] = acc * _act_grad(x[j], code)
        for i in range(w.shape[0]):
            b[i] -= lr * g[i]
            for j in range(w.shape[1]):
                w[i, j] -= lr * g[i] * x[j]
    return loss


class OnlineUpdate:
    """Eq. 22 per time step on ``net``'s own parameters (numpy views of the torch storage)."""

    def __init__(self, net: QNetwork):
        cfg = net.config
        self.net, self.gamma, self.lr, self.code = net, float(cfg.gamma), float(cfg.lr), _ACT_CODE[cfg.activation]
        self.u_max, self.u_min = float(cfg.u_max), float(cfg.u_min)
        self.weights, self.biases = typed.List(), typed.List()
        for layer in net.layers:
            self.weights.append(layer.weight.detach().numpy())
            self.biases.append(layer.bias.detach().numpy())
        self.outs = typed.List([np.zeros(cfg.inputs)] + [np.zeros(w.shape[0]) for w in self.weights])
        self.deltas = typed.List([np.zeros(w.shape[0]) for w in self.weights])
        self.q_next = np.zeros(8)

    def q(self, state) -> np.ndarray:
        """Q(s), shape (8,)."""
        _forward(self.weights, self.biases, np.asarray(state, float), self.outs, self.code)
        return self.outs[len(self.weights)].copy()

    def step(self, state, next_state, evaluation) -> float:
        """One TD step on (s, E, s'); afterwards ``self.q_next`` holds Q(s') from before it."""
        return td_step(self.weights, self.biases, state, next_state, evaluation.reshape(8), self.gamma,
                        self.lr, self.code, self.outs, self.deltas, self.q_next)

    def excitation(self, q) -> np.ndarray:
        """Eq. 18 on ``q``."""
        return preference(q, self.u_max, self.u_min)
