"""The platform law: zero command at its target, exact feed-forward, heading unwrapping, bad gain."""

import math

import numpy as np
import pytest

from coopsim.errors import ConfigError
from sim.platform import PlatformFollower, PlatformHome

XI = np.array([[1.769, 2.08, 1.0], [1.769, 1.52, 1.0]])  # grip points at home [m]
POSE = np.array([1.419, 1.8, 0.0])  # platform at home (x, y, yaw)


def _features(xi_d, xi_dot_d):
    c, v = xi_d.mean(axis=0), xi_dot_d.mean(axis=0)
    d, dd = xi_d[1] - xi_d[0], xi_dot_d[1] - xi_dot_d[0]
    return [c[0], c[1], v[0], v[1], d[0], d[1], dd[0], dd[1]]


def test_home_offsets():
    home = PlatformHome.from_poses(POSE, XI)
    assert home.r_c == pytest.approx((0.35, 0.0))
    assert home.psi_0 == pytest.approx(-math.pi / 2)


def test_at_target_the_command_is_zero():
    f = PlatformFollower(PlatformHome.from_poses(POSE, XI), gain=8.0)
    out = np.zeros(3)
    f.compute_command(POSE.tolist(), _features(XI, np.zeros((2, 3))), out)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)
    np.testing.assert_allclose(f.target, POSE, atol=1e-12)


def test_feed_forward_of_a_translation_and_a_turn():
    home = PlatformHome.from_poses(POSE, XI)
    f = PlatformFollower(home, gain=8.0)
    out = np.zeros(3)
    f.compute_command(POSE.tolist(), _features(XI, np.tile([0.3, -0.2, 0.0], (2, 1))), out)
    np.testing.assert_allclose(out, [0.3, -0.2, 0.0], atol=1e-12)
    # a rigid turn of the formation about its centroid at ω: the platform turns at ω and its centre moves on the
    # circle of radius |r_c| about the centroid: v = ω e_z × (p − c)
    w = 0.4
    c = XI.mean(axis=0)
    rot_vel = np.array([[-w * (p[1] - c[1]), w * (p[0] - c[0]), 0.0] for p in XI])
    f.compute_command(POSE.tolist(), _features(XI, rot_vel), out)
    expected_v = w * np.array([-(POSE[1] - c[1]), POSE[0] - c[0]])
    np.testing.assert_allclose(out, [*expected_v, w], atol=1e-12)


def test_heading_is_unwrapped_past_pi():
    f = PlatformFollower(PlatformHome(r_c=(0.0, 0.0), psi_0=0.0), gain=1.0)
    out = np.zeros(3)
    targets = []
    for angle in np.linspace(3.0, 3.4, 5):  # the edge direction crosses ±π
        d = [math.cos(angle), math.sin(angle)]
        f.compute_command([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, *d, 0.0, 0.0], out)
        targets.append(f.target[2])
    np.testing.assert_allclose(targets, np.linspace(3.0, 3.4, 5), atol=1e-12)


def test_bad_gain():
    with pytest.raises(ConfigError, match="platform gain"):
        PlatformFollower(PlatformHome(r_c=(0.0, 0.0), psi_0=0.0), gain=0.0)


def _plain_law(home, gain, psi_prev, pose, features):
    """The law in plain floats, as sim.platform ran it before it was compiled (the twin of sim.platform.follow)."""
    cx, cy, vx, vy, dx, dy, ddx, ddy = features
    psi = math.atan2(dy, dx)
    if psi_prev is not None:
        psi += 2.0 * math.pi * round((psi_prev - psi) / (2.0 * math.pi))
    psi_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    th_t = psi - home.psi_0
    c, s = math.cos(th_t), math.sin(th_t)
    rx, ry = home.r_c
    ox, oy = c * rx - s * ry, s * rx + c * ry
    px, py = cx - ox, cy - oy
    cmd = (vx + psi_dot * oy + gain * (px - pose[0]), vy - psi_dot * ox + gain * (py - pose[1]),
           psi_dot + gain * (th_t - pose[2]))
    return psi, cmd, (px, py, th_t)


def test_the_compiled_law_is_the_plain_law_to_the_bit():
    """Random poses and features over many turns of the heading (the unwrap crosses ±π): the compiled law's
    commands and targets are the plain-float law's, bit for bit, and through the bound call as well."""
    rng = np.random.default_rng(7)
    home = PlatformHome(r_c=(0.35, -0.1), psi_0=-1.2)
    f, g = PlatformFollower(home, gain=8.0), PlatformFollower(home, gain=8.0)
    pose, feats, out_bound = np.zeros(3), np.zeros(8), np.zeros(3)
    law = g.bind(pose, feats, out_bound)
    psi_prev = None
    for step in range(2000):
        angle = 0.01 * step * 7.3  # about 23 turns
        pose[:] = rng.normal(size=3)
        feats[:] = rng.normal(size=8)
        feats[4:6] = math.cos(angle) * rng.uniform(0.2, 2.0), math.sin(angle) * rng.uniform(0.2, 2.0)
        out = np.zeros(3)
        f.compute_command(pose.tolist(), feats.tolist(), out)
        law()
        psi_prev, cmd, target = _plain_law(home, 8.0, psi_prev, pose.tolist(), feats.tolist())
        assert out.tolist() == list(cmd) and out_bound.tolist() == list(cmd)
        assert f.target == target == g.target
    assert abs(psi_prev) > 20 * math.pi  # the heading was unwrapped across many turns


def test_homes_of_several_bases_and_their_shapes():
    """One PlatformHome per base: the law array is LAW_SIZE per base and the commands 3 per base; an empty list, a
    non-home and commands of the wrong width are refused naming what was expected."""
    from coopsim.errors import ShapeError
    from sim.platform import LAW_SIZE

    homes = [PlatformHome(r_c=(0.1, 0.0), psi_0=0.0), PlatformHome(r_c=(0.0, 0.2), psi_0=1.0)]
    f = PlatformFollower(homes, gain=8.0)
    assert f.n_bases == 2 and f.law.shape == (2 * LAW_SIZE,) and len(f.target) == 6
    for bad in ([], [homes[0], (0.0, 0.0)]):
        with pytest.raises(ConfigError, match="one per base"):
            PlatformFollower(bad)
    with pytest.raises(ShapeError, match=r"pose and out must be \(6,\) and features \(16,\)"):
        f.compute_command(np.zeros(3), np.zeros(8), np.zeros(3))
