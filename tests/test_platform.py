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
