"""What every robot believes of the others at a per-robot update (:mod:`sim.networked_control`), gathered from the
network's links in one compiled call, and each team-controller copy's observation formed from it.

:func:`gather_beliefs`, at step k, for every link l = j → i (in ``order``: receiver-major, so that robot i's links
are one contiguous block of the outputs):

    x̂_j⁽ⁱ⁾ = the last packet's x_j;  with ``extrapolate``: its ξ_d and ξ (entries 0–5) += age · ξ̇ (entries 6–8)
    age = k Δt − s_l Δt  [s]   (s_l the packet's send step; the same arithmetic as ReceivedMessages' age)
    Ŵ_j⁽ⁱ⁾ = the last packet's W_j (held)

into ``got_x`` (L, 9), ``got_w`` (L, 6), ``got_sent`` and ``got_age`` (L,) [s], each read counted in the network's
``counts`` (used, age sum, age max: :mod:`sim.network`); and for each robot i in ``copies`` (its controller a
:class:`~controller.per_robot.TeamCopy`) its belief rows ``rows[i]`` (N, 18) = [x ; W ; a] per robot — its own
this step's (``own_x``, ``own_w``, ``own_acc``: the team's observation of this step and the layer's accelerations),
robot j's the packet's (x as above, W and a held), NaN for a robot it does not hear (never written) — and from
them its team observation through :func:`sim.observation.fill_observation` itself, with R = I and the wrench map I
(the rows are already world wrenches at the grip points): x, wrench, f_int (eq. 6) and f_edge the same operations as
the team's observation of the same rows (bit for bit over a perfect network); its own base's pose and velocity
(``obs_pose``, ``obs_vel``: the believed ones) and NaN for other bases'.
"""

from __future__ import annotations

import numba
import numpy as np

from sim.network import AGE_MAX, AGE_SUM, DST, SRC, USED
from sim.observation import fill_observation


def order_links_by_receiver(link_int: np.ndarray, n_robots: int) -> tuple[np.ndarray, np.ndarray]:
    """(``order`` (L,) the links receiver-major (stable: by sender within a receiver), ``start`` (N + 1,): robot
    i's links are ``order[start[i]:start[i + 1]]``)."""
    order = np.argsort(link_int[:, DST], kind="stable").astype(np.int64)
    start = np.searchsorted(link_int[order, DST], np.arange(n_robots + 1)).astype(np.int64)
    return order, start


@numba.njit(cache=True, nogil=True)
def gather_beliefs(k, dt, extrapolate, s, order, got_x, got_w, got_sent, got_age, copies, rows, own_x, own_w,
                   own_acc):  # fmt: skip
    """The links' beliefs at step k into ``got_*`` and the copies' ``rows`` (the module docstring)."""
    link_int, belief_x, belief_stamp, counts = s.link_int, s.belief_x, s.belief_stamp, s.counts
    t = k * dt
    for p in range(order.shape[0]):
        lk = order[p]
        steps = k - belief_stamp[lk]
        counts[lk, USED] += 1
        counts[lk, AGE_SUM] += steps
        if steps > counts[lk, AGE_MAX]:
            counts[lk, AGE_MAX] = steps
        sent = belief_stamp[lk] * dt
        age = t - sent
        got_sent[p] = sent
        got_age[p] = age
        for c in range(9):
            got_x[p, c] = belief_x[lk, c]
        if extrapolate:
            for a in range(6):
                got_x[p, a] += age * got_x[p, 6 + a % 3]
        for c in range(6):
            got_w[p, c] = belief_x[lk, 9 + c]
    for q in range(copies.shape[0]):
        i = copies[q]
        for p in range(order.shape[0]):
            lk = order[p]
            if link_int[lk, DST] != i:
                continue
            j = link_int[lk, SRC]
            for c in range(9):
                rows[i, j, c] = got_x[p, c]
            for c in range(9, 18):
                rows[i, j, c] = belief_x[lk, c]
        for c in range(9):
            rows[i, i, c] = own_x[i, c]
        for c in range(6):
            rows[i, i, 9 + c] = own_w[i, c]
        for a in range(3):
            rows[i, i, 15 + a] = own_acc[i, a]


@numba.njit(cache=True, nogil=True)
def form_copy_observations(copies, rows, eye3, eye6, carried, gravity, edges, q, v, no_index, out_x, out_w,
                           out_f, out_e, no_pose, base_of, obs_pose, obs_vel, copy_pose, copy_vel):  # fmt: skip
    """Each copy robot i's team observation from ``rows[i]`` (the module docstring): ``out_x[i]`` (N, 9),
    ``out_w[i]`` (N, 6), ``out_f[i]`` (N, 3), ``out_e[i]`` (E,), and its own base's entries of ``copy_pose[i]``
    and ``copy_vel[i]`` (3B,; the others stay NaN)."""
    for c in range(copies.shape[0]):
        i = copies[c]
        r = rows[i]
        fill_observation(r[:, 0:3], r[:, 3:6], r[:, 6:9], eye3, r[:, 15:18], eye6, r[:, 9:15], carried, gravity,
                         edges, q, v, no_index, no_index, out_x[i], out_w[i], out_f[i], out_e[i], no_pose,
                         no_pose)  # fmt: skip
        b = base_of[i]
        for a in range(3):
            copy_pose[i, 3 * b + a] = obs_pose[3 * b + a]
            copy_vel[i, 3 * b + a] = obs_vel[3 * b + a]


__all__ = ["form_copy_observations", "gather_beliefs", "order_links_by_receiver"]
