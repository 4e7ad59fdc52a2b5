"""The network between the robots: one channel per directed link j → i, carrying x_j = [ξ_d ; ξ ; ξ̇] (9,) and
its send step, over preallocated ring buffers advanced by one compiled call per physics step (:func:`step_network`).

A :class:`~coopsim.scenario.network.NetworkSpec` (in seconds and Hz) becomes a :class:`NetworkModel` (in whole
physics steps, per link) through :func:`resolve_network`, which refuses what cannot be applied (a delay that is not
a whole number of steps, a rate that does not divide the physics rate, a graph leaving a robot deaf, a graph
missing a link the gain uses). :meth:`NetworkModel.create_data` makes the buffers of one run.

Step k (:func:`step_network`), in this order:

    k = 0           every receiver's belief of x_j is x_j(0) (the team starts from a known configuration, as ξ_d = ξ
                    at the start: Assumption 2), stamped 0
    k % period = 0  send, per link: the Gilbert–Elliott state steps (good → bad with p_gb, bad → good with p_bg,
                    bursty links only), the packet is lost with the state's loss probability, else it is put in the
                    ring slot of its arrival step k + d + J (J uniform in {0, …, jitter}); a packet already in that
                    slot is older (it was sent earlier): the newer replaces it (the receiver would keep the newer)
    every k         deliver, per link: the packet in slot k mod C (C = longest delay + 1) replaces the belief if it is
                    not older than it (newest by send time); an older one is dropped

The random numbers come in blocks of :data:`DRAW_BLOCK` sends × L links × 3 (jitter, state, loss), filled from
the run's generator's child (:meth:`NetworkData.refill`), so the same seed gives the same packets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref

from coopsim.errors import ConfigError
from coopsim.scenario.network import NetworkSpec
from sim.entry import entry_point

DRAW_BLOCK = 1024
"""Sends per block of random draws."""
#: columns of NetworkModel.link_int / .link_p / NetworkData.counts
SRC, DST, DELAY, JITTER = range(4)
LOSS_GOOD, LOSS_BAD, P_GB, P_BG = range(4)
BAD, SENT, LOST, DELIVERED, STALE = range(5)


def build_links(spec: NetworkSpec, n: int, edges: np.ndarray, gain_uses: np.ndarray | None) -> np.ndarray:
    """The directed links (L, 2) (sender, receiver), sorted, of ``spec.graph`` for ``n`` robots (``edges`` the rigid
    ones; ``gain_uses`` (N, N) bool: robot i's input uses x_j, None for a controller that is not a gain).
    ConfigError naming ``network.graph`` for a robot index out of range, a robot hearing no one, or (with a gain)
    a link the gain uses and the graph lacks."""
    graph = spec.graph
    if graph == "auto":
        graph = "full" if gain_uses is None else "gain"
    if graph == "full":
        pairs = {(j, i) for i in range(n) for j in range(n) if i != j}
    elif graph == "gain":
        pairs = {(j, i) for i in range(n) for j in range(n) if i != j and gain_uses[i, j]}
    elif graph == "formation":
        pairs = {
            (int(a), int(b)) for i, j in np.asarray(edges, int).reshape(-1, 2) for a, b in ((i, j), (j, i))
        }
    elif graph == "local":
        pairs = set()
    else:
        bad = [p for p in graph if max(p) >= n]
        if bad:
            raise ConfigError(
                f"network.graph: robot indices must be 0..{n - 1} (the team has {n} robots); received {bad}"
            )
        pairs = set(graph) if spec.directed else {q for i, j in graph for q in ((i, j), (j, i))}
    deaf = [i for i in range(n) if not any(dst == i for _, dst in pairs)]
    if deaf:
        why = " (the gain uses no other robot's state: run it without a [network])" if graph == "gain" else ""
        raise ConfigError(
            f"network.graph = {spec.graph!r} leaves robot(s) {deaf} hearing no one{why}; expected a "
            "graph in which every robot hears at least one other"
        )
    if gain_uses is not None:
        missing = sorted(
            (j, i) for i in range(n) for j in range(n) if i != j and gain_uses[i, j] and (j, i) not in pairs
        )
        if missing:
            raise ConfigError(
                f"network.graph = {spec.graph!r} lacks links (sender, receiver) {missing} whose states "
                "the gain uses (its block K_ij is nonzero); use graph = 'auto', or a decentralised "
                "gain designed on this graph"
            )
    return np.array(sorted(pairs), np.int64).reshape(-1, 2)


@dataclass(frozen=True, eq=False)
class NetworkModel:
    """What does not change during a run: ``link_int`` (L, 4) [sender, receiver, delay, jitter] (steps),
    ``link_p`` (L, 4) [loss good, loss bad, p_gb, p_bg], ``period`` (steps between sends), ``capacity`` C (ring
    slots: the longest delay + 1), ``random`` (any draw needed), ``extrapolate`` (the belief), ``n_robots``."""

    link_int: np.ndarray
    link_p: np.ndarray
    period: int
    capacity: int
    random: bool
    extrapolate: bool
    n_robots: int

    @property
    def n_links(self) -> int:
        return len(self.link_int)

    def create_data(self, rng: np.random.Generator, state: tuple) -> NetworkData:
        """The buffers of one run, drawing from ``rng``; ``state``: the senders' (ξ_d, ξ, ξ̇) (N, 3) each."""
        return NetworkData(self, rng, state)


def resolve_network(
    spec: NetworkSpec, n_robots: int, edges: np.ndarray, dt: float, gain_uses: np.ndarray | None = None
) -> NetworkModel:
    """``spec`` in physics steps of ``dt`` [s] for ``n_robots`` (see :func:`build_links` and
    :meth:`~coopsim.scenario.network.NetworkSpec.check_timing`)."""
    links = build_links(spec, n_robots, edges, gain_uses)
    delay, jitter, period = spec.check_timing(dt)
    n_links = len(links)
    link_int = np.column_stack([links, np.full(n_links, delay), np.full(n_links, jitter)]).astype(np.int64)
    link_p = np.tile([spec.loss, spec.loss_bad, spec.p_gb, spec.p_bg], (n_links, 1)).astype(float)
    return NetworkModel(
        link_int=link_int,
        link_p=link_p,
        period=period,
        capacity=delay + jitter + 1,
        random=bool(jitter or not spec.lossless),
        extrapolate=spec.belief == "extrapolate",
        n_robots=int(n_robots),
    )


@structref.register
class NetworkArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class NetworkArrays(structref.StructRefProxy):
    """The named arrays of one run's network (the fields of :data:`FIELDS`), as :func:`step_network` sees them:
    one argument per call (each array argument of a compiled call costs its unboxing, ~70 ns here)."""


structref.define_boxing(NetworkArraysType, NetworkArrays)
_I1, _I2, _F2, _F3 = types.int64[::1], types.int64[:, ::1], types.float64[:, ::1], types.float64[:, :, ::1]
_FA2 = types.Array(types.float64, 2, "A")
#: the fields of NetworkArrays: the model's link_int, link_p, period; the senders' state now (N, 3) each (views of
#: the impedance layer's); the data's buffers
FIELDS = {
    "link_int": _I2,
    "link_p": _F2,
    "period": types.int64,
    "xi_d": _FA2,
    "xi": _FA2,
    "xi_dot": _FA2,
    "ring_stamp": _I2,
    "ring_x": _F3,
    "belief_stamp": _I1,
    "belief_x": _F2,
    "counts": _I2,
    "draws": _F3,
}
NETWORK_ARRAYS = NetworkArraysType(list(FIELDS.items()))


@numba.njit(cache=True)
def _new_network_arrays(
    link_int, link_p, period, xi_d, xi, xi_dot, ring_stamp, ring_x, belief_stamp, belief_x, counts, draws
):
    s = structref.new(NETWORK_ARRAYS)
    s.link_int, s.link_p, s.period, s.xi_d, s.xi, s.xi_dot = link_int, link_p, period, xi_d, xi, xi_dot
    s.ring_stamp, s.ring_x, s.belief_stamp, s.belief_x = ring_stamp, ring_x, belief_stamp, belief_x
    s.counts, s.draws = counts, draws
    return s


class NetworkData:
    """One run's buffers: the rings ``ring_stamp`` (L, C) (send step, −1 empty) and ``ring_x`` (L, C, 9), the
    receivers' beliefs ``belief_stamp`` (L,) and ``belief_x`` (L, 9) (link l's receiver's belief of its sender),
    ``counts`` (L, 5) [bad state, sent, lost, delivered, stale], the random ``draws`` (block, L, 3); ``state``:
    the senders' (ξ_d, ξ, ξ̇) (N, 3) each, the arrays the sends read (the impedance layer's views in a run)."""

    def __init__(self, model: NetworkModel, rng: np.random.Generator, state: tuple) -> None:
        n_links, cap = model.n_links, model.capacity
        self.model, self.rng = model, rng
        self.ring_stamp = np.full((n_links, cap), -1, np.int64)
        self.ring_x = np.zeros((n_links, cap, 9))
        self.belief_stamp = np.zeros(n_links, np.int64)
        self.belief_x = np.zeros((n_links, 9))
        self.counts = np.zeros((n_links, 5), np.int64)
        self.draws = np.zeros((DRAW_BLOCK if model.random else 1, n_links, 3))
        self.arrays = _new_network_arrays(
            np.ascontiguousarray(model.link_int),
            np.ascontiguousarray(model.link_p),
            model.period,
            *state,
            self.ring_stamp,
            self.ring_x,
            self.belief_stamp,
            self.belief_x,
            self.counts,
            self.draws,
        )
        """The :class:`NetworkArrays` over these buffers (what :func:`step_network` takes)."""

    def refill(self) -> None:
        """The next block of uniform draws in [0, 1) (only when the model needs any)."""
        if self.model.random:
            self.rng.random(out=self.draws)

    def bind(self):
        """``step(k)``: refill the draws when a block is used up, then :func:`step_network` (its compiled entry
        point, called past numba's type dispatch)."""
        s, refill = self.arrays, self.refill
        every = self.model.period * DRAW_BLOCK if self.model.random else 0
        kernel = entry_point(step_network, 0, s)

        def step(k: int) -> None:
            if every and k % every == 0:
                refill()
            kernel(k, s)

        return step


@numba.njit(cache=True, nogil=True)
def step_network(k, s):
    """Step k of every link (the module docstring): beliefs at k = 0, the sends at k % period = 0 (the senders'
    state now), then the deliveries; ``draws`` row (k / period) mod block."""
    link_int, link_p, ring_stamp, ring_x, counts, draws = (
        s.link_int,
        s.link_p,
        s.ring_stamp,
        s.ring_x,
        s.counts,
        s.draws,
    )
    belief_x, belief_stamp, xi_d, xi, xi_dot = s.belief_x, s.belief_stamp, s.xi_d, s.xi, s.xi_dot
    n_links, cap = ring_stamp.shape
    if k == 0:
        for lk in range(n_links):
            src = link_int[lk, SRC]
            for a in range(3):
                belief_x[lk, a], belief_x[lk, 3 + a], belief_x[lk, 6 + a] = (
                    xi_d[src, a],
                    xi[src, a],
                    xi_dot[src, a],
                )
            belief_stamp[lk] = 0
    if k % s.period == 0:
        row = (k // s.period) % draws.shape[0]
        for lk in range(n_links):
            counts[lk, SENT] += 1
            bad = counts[lk, BAD]
            if link_p[lk, P_GB] > 0.0:  # bursty: the chain steps once per packet
                u = draws[row, lk, 1]
                bad = (0 if u < link_p[lk, P_BG] else 1) if bad else (1 if u < link_p[lk, P_GB] else 0)
                counts[lk, BAD] = bad
            p = link_p[lk, LOSS_BAD] if bad else link_p[lk, LOSS_GOOD]
            if p > 0.0 and draws[row, lk, 2] < p:
                counts[lk, LOST] += 1
                continue
            d = link_int[lk, DELAY]
            jitter = link_int[lk, JITTER]
            if jitter > 0:
                d += min(int(draws[row, lk, 0] * (jitter + 1)), jitter)
            slot = (k + d) % cap
            if ring_stamp[lk, slot] >= 0:  # an older packet arriving in the same step: superseded
                counts[lk, STALE] += 1
            ring_stamp[lk, slot] = k
            src = link_int[lk, SRC]
            for a in range(3):
                ring_x[lk, slot, a], ring_x[lk, slot, 3 + a] = xi_d[src, a], xi[src, a]
                ring_x[lk, slot, 6 + a] = xi_dot[src, a]
    slot = k % cap
    for lk in range(n_links):
        stamp = ring_stamp[lk, slot]
        if stamp < 0:
            continue
        ring_stamp[lk, slot] = -1
        if stamp >= belief_stamp[lk]:
            belief_stamp[lk] = stamp
            for c in range(9):
                belief_x[lk, c] = ring_x[lk, slot, c]
            counts[lk, DELIVERED] += 1
        else:  # overtaken by a newer packet
            counts[lk, STALE] += 1


__all__ = [
    "DRAW_BLOCK",
    "FIELDS",
    "NetworkArrays",
    "NetworkData",
    "NetworkModel",
    "build_links",
    "resolve_network",
    "step_network",
]
