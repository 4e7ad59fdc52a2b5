"""The network model (sim.network) on its own: exact delays, loss statistics within binomial bounds, the
Gilbert–Elliott bursts' mean length, the send rate, jitter and out-of-order packets, determinism, and the
[network] table's refusals (coopsim.scenario.network)."""

import math
import re

import numpy as np
import pytest

from coopsim.errors import ConfigError
from coopsim.scenario.network import NETWORK_KEYS, NetworkSpec
from sim.network import BAD, DELIVERED, LOST, SENT, STALE, build_links, resolve_network

DT = 1e-3
RING4 = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])


def _spec(**values) -> NetworkSpec:
    return NetworkSpec.from_table(values)


class Channel:
    """A network of ``n`` robots whose state at step k encodes k (every entry of x_j is 1000 j + k), stepped by
    hand; ``lost[k]`` how many packets were lost at step k."""

    def __init__(self, spec: NetworkSpec, n: int = 4, seed: int = 0, gain_uses=None) -> None:
        self.model = resolve_network(spec, n, RING4[:n] if n == 4 else np.array([[0, 1]]), DT, gain_uses)
        self.x = np.zeros((n, 9))
        self.data = self.model.create_data(
            np.random.default_rng(seed), (self.x[:, :3], self.x[:, 3:6], self.x[:, 6:])
        )
        self.n = n

    def run(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """(belief stamps (steps, L), losses per step (steps, L))."""
        m, d = self.model, self.data
        stamps, lost = np.zeros((steps, m.n_links), np.int64), np.zeros((steps, m.n_links), np.int64)
        step = d.bind()
        for k in range(steps):
            self.x[:] = 1000.0 * np.arange(self.n)[:, None] + k
            before = d.counts[:, LOST].copy()
            step(k)
            stamps[k], lost[k] = d.belief_stamp, d.counts[:, LOST] - before
        return stamps, lost


@pytest.mark.parametrize("delay_steps", [0, 1, 5, 17])
def test_a_delay_of_k_steps_delivers_exactly_k_steps_late(delay_steps):
    """Every step k ≥ d the belief is the packet sent at k − d, whose payload is the sender's state then."""
    ch = Channel(_spec(delay=delay_steps * DT))
    stamps, _ = ch.run(60)
    k = np.arange(60)
    expected = np.maximum(k - delay_steps, 0)
    np.testing.assert_array_equal(stamps, np.repeat(expected[:, None], ch.model.n_links, axis=1))
    src = ch.model.link_int[:, 0]
    np.testing.assert_array_equal(ch.data.belief_x, (1000.0 * src + 59 - delay_steps)[:, None] * np.ones(9))


def test_independent_loss_rate_within_four_sigma_of_the_binomial():
    """p = 0.1 over 12 links × 20000 sends: each link's count within 4σ = 4 √(n p (1 − p)) of n p, and the
    receivers keep the last packet that got through (a lost packet never changes a belief)."""
    p, steps = 0.1, 20000
    stamps, lost = Channel(_spec(loss=p)).run(steps)
    per_link = lost.sum(axis=0)
    bound = 4.0 * math.sqrt(steps * p * (1 - p))
    assert np.all(np.abs(per_link - steps * p) <= bound), (per_link, steps * p, bound)
    changed = np.diff(stamps, axis=0) != 0
    np.testing.assert_array_equal(changed, lost[1:] == 0)


def test_gilbert_elliott_bursts_have_the_configured_mean_length():
    """p_gb = 0.02, p_bg = 0.2, loss 0 when good, 1 when bad: runs of consecutive losses (the bad spells) last
    1/p_bg = 5 packets on average, within 8 % over a seeded 150000-packet sequence (≈ 2700 bursts of a geometric
    length with σ = √(1 − p_bg)/p_bg = 4.5: the mean's σ is 0.09, 8 % is 4.5σ); the long-run loss rate is the
    chain's stationary bad share p_gb/(p_gb + p_bg) = 0.0909, within 10 %."""
    p_gb, p_bg, steps = 0.02, 0.2, 150000
    _, lost = Channel(_spec(p_gb=p_gb, p_bg=p_bg), n=2).run(steps)
    seq = lost[:, 0]
    edges = np.diff(np.concatenate([[0], seq, [0]]))
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert len(lengths) > 2000
    assert abs(lengths.mean() - 1 / p_bg) <= 0.08 / p_bg, lengths.mean()
    assert abs(seq.mean() - p_gb / (p_gb + p_bg)) <= 0.1 * p_gb / (p_gb + p_bg), seq.mean()


def test_independent_loss_has_no_bursts():
    """With p_gb = 0 (Bernoulli) the runs of losses are geometric with mean 1/(1 − p): 1.11 for p = 0.1, within 5 %."""
    _, lost = Channel(_spec(loss=0.1), n=2).run(50000)
    edges = np.diff(np.concatenate([[0], lost[:, 0], [0]]))
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert abs(lengths.mean() - 1 / 0.9) <= 0.05 / 0.9


def test_the_send_rate_sends_every_period_steps():
    """100 Hz at 1 kHz: a packet every 10 steps (k = 0, 10, …), a belief stamped with the last send."""
    ch = Channel(_spec(rate=100.0, delay=0.003))
    stamps, _ = ch.run(95)
    assert ch.model.period == 10
    np.testing.assert_array_equal(ch.data.counts[:, SENT], np.full(ch.model.n_links, 10))
    k = np.arange(95)
    expected = np.maximum((k - 3) // 10 * 10, 0)
    np.testing.assert_array_equal(stamps[:, 0], expected)


def test_jitter_delays_within_its_range_and_the_newest_packet_wins():
    """Delay 2 + jitter up to 3 steps: every belief is 2 to 5 steps old once running, never goes back in time
    (packets overtaken are counted stale, not used), and every delay in 2…5 occurs."""
    ch = Channel(_spec(delay=0.002, jitter=0.003))
    stamps, _ = ch.run(3000)
    k = np.arange(3000)[:, None]
    age = (k - stamps)[10:]
    assert age.min() >= 2 and age.max() <= 5 + 3  # 5 at arrival; a lost race holds the belief a little longer
    assert np.all(np.diff(stamps, axis=0) >= 0)
    assert set(np.unique(age)) >= {2, 3, 4, 5}
    c = ch.data.counts
    assert np.all(c[:, STALE] > 0)
    in_flight = c[:, SENT] - c[:, DELIVERED] - c[:, STALE] - c[:, LOST]
    assert np.all((in_flight >= 0) & (in_flight <= 6))


def test_the_same_seed_gives_the_same_packets_and_another_seed_others():
    spec = _spec(delay=0.002, jitter=0.004, loss=0.2, p_gb=0.05, p_bg=0.3, loss_bad=0.9)
    a, b, c = (Channel(spec, seed=s) for s in (3, 3, 4))
    ra, rb, rc = a.run(3000), b.run(3000), c.run(3000)
    np.testing.assert_array_equal(ra[0], rb[0])
    np.testing.assert_array_equal(a.data.belief_x, b.data.belief_x)
    np.testing.assert_array_equal(a.data.counts, b.data.counts)
    assert not np.array_equal(ra[0], rc[0])
    assert a.data.counts[:, BAD].dtype == np.int64


def test_links_of_each_graph():
    edges = np.array([[0, 1], [1, 2]])
    full = build_links(_spec(graph="full"), 3, edges, None)
    assert len(full) == 6 and {tuple(r) for r in full} == {
        (i, j) for i in range(3) for j in range(3) if i != j
    }
    assert {tuple(r) for r in build_links(_spec(graph="formation"), 3, edges, None)} == {
        (0, 1),
        (1, 0),
        (1, 2),
        (2, 1),
    }
    assert {tuple(r) for r in build_links(_spec(graph=[[0, 2], [2, 1]]), 3, edges, None)} == {
        (0, 2),
        (2, 0),
        (2, 1),
        (1, 2),
    }
    directed = _spec(graph=[[0, 1], [1, 2], [2, 0]], directed=True)
    assert {tuple(r) for r in build_links(directed, 3, edges, None)} == {(0, 1), (1, 2), (2, 0)}
    uses = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 1]], bool)  # a formation-structured gain: auto = its links
    assert {tuple(r) for r in build_links(_spec(), 3, edges, uses)} == {(0, 1), (1, 0), (1, 2), (2, 1)}


@pytest.mark.parametrize(("graph", "deaf"), [("local", "[0, 1, 2]"), ([[0, 1], [1, 2]], "[0]")])
def test_a_graph_leaving_a_robot_deaf_is_refused_naming_the_field(graph, deaf):
    """``local``, or directed links 0 → 1 → 2 (robot 0 hears no one)."""
    spec = _spec(graph=graph, directed=not isinstance(graph, str))
    with pytest.raises(
        ConfigError, match=r"network\.graph = .* leaves robot\(s\) " + re.escape(deaf) + " hearing no one"
    ):
        build_links(spec, 3, np.array([[0, 1], [1, 2]]), None)


def test_a_local_gain_with_auto_is_refused_saying_it_needs_no_network():
    with pytest.raises(ConfigError, match="uses no other robot's state"):
        build_links(_spec(), 2, np.array([[0, 1]]), np.eye(2, dtype=bool))


def test_a_graph_missing_a_link_the_gain_uses_is_refused():
    with pytest.raises(ConfigError, match=r"network\.graph = 'formation' lacks links .*\(0, 2\)"):
        build_links(_spec(graph="formation"), 3, np.array([[0, 1], [1, 2]]), np.ones((3, 3), bool))


def test_a_robot_index_out_of_range_is_refused():
    with pytest.raises(ConfigError, match=r"network\.graph: robot indices must be 0\.\.2"):
        build_links(_spec(graph=[[0, 3]]), 3, np.array([[0, 1]]), None)


@pytest.mark.parametrize("key", ["loss", "loss_bad", "p_gb", "p_bg"])
@pytest.mark.parametrize("value", [-0.1, 1.5, True, "0.1"])
def test_a_probability_outside_0_1_is_refused_naming_the_field(key, value):
    with pytest.raises(ConfigError, match=rf"network\.{key} must be a probability in \[0, 1\]; received"):
        _spec(**{key: value})


def test_a_delay_that_is_not_whole_steps_is_refused_with_the_nearest_values():
    with pytest.raises(
        ConfigError,
        match=r"network\.delay = 0\.0025 s is not a whole number of physics steps.*"
        r"nearest: 0\.002 s \(2 steps\) or 0\.003 s \(3 steps\)",
    ):
        resolve_network(_spec(delay=0.0025), 2, np.array([[0, 1]]), DT)
    with pytest.raises(ConfigError, match=r"network\.jitter"):
        resolve_network(_spec(jitter=0.0001), 2, np.array([[0, 1]]), DT)


def test_a_rate_that_does_not_divide_the_physics_rate_is_refused_with_the_nearest():
    with pytest.raises(
        ConfigError, match=r"network\.rate = 300 Hz does not divide.*nearest: 250 Hz or 333\.333 Hz"
    ):
        resolve_network(_spec(rate=300.0), 2, np.array([[0, 1]]), DT)
    with pytest.raises(ConfigError, match=r"network\.rate"):
        resolve_network(_spec(rate=2000.0), 2, np.array([[0, 1]]), DT)


def test_the_table_turns_the_network_on_and_refuses_unknown_keys():
    assert not NetworkSpec().enabled
    assert _spec().enabled and not _spec(enabled=False).enabled
    over = NetworkSpec.from_table({"loss": 0.2}, base=_spec(delay=0.004))
    assert (over.delay, over.loss, over.enabled) == (0.004, 0.2, True)
    with pytest.raises(
        ConfigError, match=r"network: unknown key\(s\) 'los'; valid keys: " + ", ".join(NETWORK_KEYS)
    ):
        _spec(los=0.1)
    for bad, match in (
        ({"belief": "guess"}, "network.belief must be one of hold, extrapolate"),
        ({"graph": "ring"}, "network.graph: unknown graph 'ring'"),
        ({"graph": [[0, 0]]}, "two different robot indices"),
        ({"graph": [[0, 1], [1, 0]]}, "a link is listed twice"),
        ({"graph": "full", "directed": True}, "needs an explicit list"),
        ({"p_gb": 0.1, "p_bg": 0.0}, "network.p_bg must be > 0"),
        ({"delay": -0.001}, r"network.delay \[s\] must be a finite number >= 0"),
        ({"rate": 0}, r"network.rate \[Hz\] must be a finite number > 0"),
    ):
        with pytest.raises(ConfigError, match=match):
            _spec(**bad)


def test_a_lossless_fixed_delay_network_draws_nothing():
    """No random draw without jitter or loss (the run's generator's child is never used)."""
    model = resolve_network(_spec(delay=0.003), 2, np.array([[0, 1]]), DT)
    assert not model.random and model.capacity == 4
    spec = _spec(p_gb=0.1, p_bg=0.5, loss_bad=0.0)
    assert spec.lossless and not resolve_network(spec, 2, np.array([[0, 1]]), DT).random


def test_the_timing_is_checked_without_an_engine():
    """NetworkSpec.check_timing (what a scenario can call at load, with the scenes' 1 ms step): whole steps."""
    assert _spec(delay=0.004, jitter=0.002, rate=250.0).check_timing(DT) == (4, 2, 4)
    with pytest.raises(ConfigError, match=r"network\.delay = 0\.0005 s"):
        _spec(delay=0.0005).check_timing(DT)
