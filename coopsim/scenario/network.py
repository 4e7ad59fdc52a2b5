"""The scenario's ``[network]`` table: how the robots talk to each other (:class:`NetworkSpec`), off by default.

When the network is on, each robot computes its own input u_i from its own fresh state and the last states it has
*received* from the others (the per-robot controller, :mod:`controller.per_robot`; the stage that runs it,
:mod:`sim.networked_control`; the network itself, :mod:`sim.network`). Every directed link j → i of the
communication graph carries robot j's state x_j = [ξ_d ; ξ ; ξ̇] (9,) with its send time, and is one channel:

    sent every ``rate`` [Hz] (None: every physics step; the physics rate divided by a whole number)
    delayed by ``delay`` + J [s], J drawn per packet uniformly from {0, Δt, …, ``jitter``} (whole physics steps)
    lost with probability ``loss`` in the channel's good state and ``loss_bad`` in its bad state; the state is a
    Gilbert–Elliott chain stepped once per packet: good → bad with ``p_gb``, bad → good with ``p_bg`` (a bad
    spell lasts 1/p_bg packets on average; ``p_gb`` = 0, the default, is independent Bernoulli loss ``loss``)

A receiver keeps the newest packet by send time (packets may arrive out of order under jitter). ``belief``: what
robot i uses for x_j between packets — ``hold`` (the last received x_j as it was) or ``extrapolate`` (its ξ_d and ξ
advanced by its ξ̇ times the packet's age; ξ̇ itself held).

``graph``: which robots hear which — ``auto`` (a linear gain: the links its K uses, robot i hears j where the block
K_ij ≠ 0, so the decentralised gain's structure for that gain; any other controller: ``full``), ``full``,
``formation`` (the rigid edges, both ways), ``local`` (nobody: refused, it leaves every robot deaf), or an
explicit list of robot pairs ``[[i, j], …]`` — undirected, or directed sender → receiver with ``directed = true``.
A graph that leaves a robot hearing no one is refused when the run is built (naming ``network.graph``); so is a
delay, jitter or rate that is not a whole number of physics steps (naming the field and the nearest values).

``compile_perfect``: a perfect network (zero delay and jitter, no loss, a send every step, every link the gain
needs) with a linear gain runs today's compiled path — the same bits as a run without a network; false runs the
per-robot path anyway (the same u up to the summation order: for comparisons and benchmarks).

Giving the table turns the network on (``enabled`` defaults to true there; ``enabled = false`` turns it off again).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from coopsim.checks import check_flag, check_number, freeze, read_table
from coopsim.errors import ConfigError

GRAPH_NAMES = ("auto", "full", "formation", "local")
"""The named communication graphs (besides an explicit list of pairs)."""
BELIEFS = ("hold", "extrapolate")
"""What a receiver uses between packets."""


def _probability(value: Any, name: str) -> float:
    ok = not isinstance(value, bool) and isinstance(value, int | float) and 0.0 <= float(value) <= 1.0
    if not ok:
        raise ConfigError(f"network.{name} must be a probability in [0, 1]; received {value!r}")
    return float(value)


def _check_graph(value: Any, directed: bool) -> str | tuple[tuple[int, int], ...]:
    """A graph name, or the explicit pairs as a tuple of int pairs (robot indices are checked against the team
    when the run is built)."""
    if isinstance(value, str):
        if value not in GRAPH_NAMES:
            raise ConfigError(
                f"network.graph: unknown graph {value!r}; expected one of {', '.join(GRAPH_NAMES)} or "
                "a list of robot pairs [[i, j], ...]"
            )
        return value
    if not isinstance(value, list | tuple):
        raise ConfigError(
            f"network.graph: expected one of {', '.join(GRAPH_NAMES)} or a list of robot pairs "
            f"[[i, j], ...]; received {value!r}"
        )
    pairs = []
    for pair in value:
        if (
            not (
                isinstance(pair, list | tuple)
                and len(pair) == 2
                and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in pair)
            )
            or pair[0] == pair[1]
        ):
            kind = "(sender, receiver)" if directed else "(i, j)"
            raise ConfigError(
                f"network.graph: every entry must be a pair {kind} of two different robot indices "
                f">= 0; received {pair!r}"
            )
        pairs.append((int(pair[0]), int(pair[1])))
    seen = {p if directed else tuple(sorted(p)) for p in pairs}
    if len(seen) != len(pairs):
        raise ConfigError(f"network.graph: a link is listed twice; received {value!r}")
    return tuple(pairs)


@dataclass(frozen=True)
class NetworkSpec:
    """The ``[network]`` table (see the module docstring): ``enabled``; ``delay`` and ``jitter`` [s]; ``rate``
    [Hz] or None; ``loss``, ``loss_bad``, ``p_gb``, ``p_bg`` (probabilities); ``graph`` and ``directed``;
    ``belief``; ``compile_perfect``. Times are checked against the physics step when the run is built
    (:func:`sim.network.resolve_network`)."""

    enabled: bool = False
    delay: float = 0.0
    jitter: float = 0.0
    rate: float | None = None
    loss: float = 0.0
    loss_bad: float = 1.0
    p_gb: float = 0.0
    p_bg: float = 1.0
    graph: str | tuple = "auto"
    directed: bool = False
    belief: str = "hold"
    compile_perfect: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "enabled", check_flag(self.enabled, "network.enabled"))
        set_(self, "delay", check_number(self.delay, "network.delay [s]", 0.0))
        set_(self, "jitter", check_number(self.jitter, "network.jitter [s]", 0.0))
        if self.rate is not None:
            set_(self, "rate", check_number(self.rate, "network.rate [Hz]", 0.0, strict=True))
        for name in ("loss", "loss_bad", "p_gb", "p_bg"):
            set_(self, name, _probability(getattr(self, name), name))
        if self.p_gb > 0 and self.p_bg == 0:
            raise ConfigError(
                "network.p_bg must be > 0 when p_gb > 0 (the channel would stay bad forever after its "
                f"first bad packet); received p_gb = {self.p_gb}, p_bg = 0"
            )
        set_(self, "directed", check_flag(self.directed, "network.directed"))
        set_(self, "graph", _check_graph(freeze(self.graph), self.directed))
        if self.directed and isinstance(self.graph, str):
            raise ConfigError(
                f"network.directed = true needs an explicit list of (sender, receiver) links as "
                f"network.graph; received the named graph {self.graph!r}"
            )
        if self.belief not in BELIEFS:
            raise ConfigError(f"network.belief must be one of {', '.join(BELIEFS)}; received {self.belief!r}")
        set_(self, "compile_perfect", check_flag(self.compile_perfect, "network.compile_perfect"))

    @classmethod
    def from_table(cls, table: Mapping[str, Any], base: NetworkSpec | None = None) -> NetworkSpec:
        """The ``[network]`` table over ``base`` (default: off); the table turns the network on unless it says
        ``enabled = false``. Unknown keys are refused, listing the valid ones."""
        values = dict(read_table(table, NETWORK_KEYS, "network"))
        values.setdefault("enabled", True)
        return dataclasses.replace(base or cls(), **values)

    def check_timing(self, dt: float) -> tuple[int, int, int]:
        """(delay, jitter, send period) in whole physics steps of ``dt`` [s]; ConfigError naming the field and the
        nearest whole-step values otherwise (:func:`resolve_steps`, :func:`resolve_period`)."""
        return resolve_steps(self.delay, dt, "delay"), resolve_steps(self.jitter, dt, "jitter"), \
            resolve_period(self.rate, dt)  # fmt: skip

    @property
    def bursty(self) -> bool:
        """Whether the Gilbert–Elliott chain can leave its good state."""
        return self.p_gb > 0.0

    @property
    def lossless(self) -> bool:
        """No packet can be lost."""
        return self.loss == 0.0 and (not self.bursty or self.loss_bad == 0.0)

    @property
    def perfect_timing(self) -> bool:
        """Zero delay and jitter, a send every physics step: a packet is received in the step it is sent."""
        return self.delay == 0.0 and self.jitter == 0.0 and self.rate is None


def resolve_steps(seconds: float, dt: float, name: str) -> int:
    """``seconds`` as a whole number of physics steps of ``dt`` [s] (to 1e-9); ConfigError naming ``network.<name>``
    and the two nearest whole-step values otherwise."""
    steps = seconds / dt
    k = round(steps)
    if abs(steps - k) > 1e-9 * max(1.0, steps):
        lo, hi = math.floor(steps), math.ceil(steps)
        raise ConfigError(
            f"network.{name} = {seconds:g} s is not a whole number of physics steps (Δt = {dt:g} s, "
            f"{steps:.6g} steps); nearest: {lo * dt:g} s ({lo} steps) or {hi * dt:g} s ({hi} steps)"
        )
    return int(k)


def resolve_period(rate: float | None, dt: float) -> int:
    """Physics steps between sends: 1 for ``rate`` None, else 1 / (rate · dt), a whole number ≥ 1 (ConfigError
    naming ``network.rate`` and the nearest rates that divide the physics rate)."""
    if rate is None:
        return 1
    steps = 1.0 / (rate * dt)
    k = round(steps)
    if k < 1 or abs(steps - k) > 1e-9 * max(1.0, steps):
        lo, hi = max(1, math.floor(steps)), max(1, math.ceil(steps))
        raise ConfigError(
            f"network.rate = {rate:g} Hz does not divide the physics rate {1.0 / dt:g} Hz (1/(rate·Δt) "
            f"= {steps:.6g} steps); nearest: {1.0 / (hi * dt):g} Hz or {1.0 / (lo * dt):g} Hz"
        )
    return int(k)


NETWORK_KEYS = tuple(f.name for f in dataclasses.fields(NetworkSpec))
"""The keys of a scenario's ``[network]`` table."""

__all__ = ["BELIEFS", "GRAPH_NAMES", "NETWORK_KEYS", "NetworkSpec", "resolve_period", "resolve_steps"]
