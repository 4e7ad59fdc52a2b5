"""What a scene is made of: the arms' mounting on the platform, the grip points at ``home``, the carried object.

``SCENE_BAR`` and ``SCENE_FREE`` are the paper's two-arm scenes (NOTES §6: grip points (1.769, 2.08, 1.0) and
(1.769, 1.52, 1.0) m); :func:`make_triangle_layout` is a three-arm scene holding a triangular plate, for later work.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coopsim.errors import ConfigError
from models.arms.lwr import N_JOINTS

OBJECT_KINDS = ("bar", "plate")
POSTURE_PREFERENCE = (0.0, 0.8, 0.0, 1.6, 0.0, 0.8, 0.0)
"""Null-space target of the home IK [rad]: elbow up, wrist bent down, joints 1, 3, 5, 7 centred."""


@dataclass(frozen=True)
class ObjectSpec:
    """The carried object: ``kind`` is ``"bar"`` (split by ``bar_axial``) or ``"plate"`` (one rigid body)."""

    kind: str
    mass: float
    """[kg]"""


@dataclass(frozen=True)
class SceneLayout:
    """Everything a scene is made from. Mount poses are in the platform frame; grip points are world positions at
    ``home``, with the platform at ``platform_home`` = (x [m], y [m], yaw [rad])."""

    name: str
    mounts: tuple[tuple[float, float, float], ...]
    """Per arm: x, y [m] of the arm's base on the platform top, and the base's yaw [rad] (its forward direction)."""
    grips: tuple[tuple[float, float, float], ...]
    platform_home: tuple[float, float, float]
    obj: ObjectSpec | None = None
    posture: tuple[float, ...] = field(default=POSTURE_PREFERENCE)

    def __post_init__(self) -> None:
        if len(self.mounts) != len(self.grips) or len(self.mounts) < 1:
            raise ConfigError(
                f"layout {self.name!r}: expected one grip point per mount, received {len(self.mounts)} "
                f"mounts and {len(self.grips)} grips"
            )
        for field_name, expected in (("mounts", "(x, y, yaw)"), ("grips", "(x, y, z)")):
            shape = np.shape(getattr(self, field_name))
            if shape != (self.n_arms, 3):
                raise ConfigError(
                    f"layout {self.name!r}: {field_name}: expected one {expected} per arm, shape "
                    f"({self.n_arms}, 3), but received shape {shape}"
                )
        if np.shape(self.posture) != (N_JOINTS,):
            raise ConfigError(
                f"layout {self.name!r}: posture: expected {N_JOINTS} joint angles [rad] but received "
                f"{self.posture!r}"
            )
        if np.shape(self.platform_home) != (3,):
            raise ConfigError(
                f"layout {self.name!r}: platform_home: expected (x, y, yaw) but received "
                f"{self.platform_home!r}"
            )
        if self.obj is not None and self.obj.kind not in OBJECT_KINDS:
            raise ConfigError(
                f"layout {self.name!r}: unknown object kind {self.obj.kind!r}; options: "
                f"{', '.join(OBJECT_KINDS)}"
            )
        if self.obj is not None and self.obj.kind == "bar" and len(self.grips) != 2:
            raise ConfigError(f"layout {self.name!r}: a bar needs 2 arms, got {len(self.grips)}")

    @property
    def n_arms(self) -> int:
        """N, the number of arms."""
        return len(self.mounts)

    def tool_rotation_home(self, k: int) -> np.ndarray:
        """R_world_tool of arm k at home: the tool points down and its x axis back at the arm's base, which is the
        q = 0 flange frame pitched by 180° about the base's y axis (joint 7 then sits mid-range)."""
        pitch_y = np.diag([-1.0, 1.0, -1.0])
        return rotation_z(self.platform_home[2] + self.mounts[k][2]) @ pitch_y


def rotation_z(yaw: float) -> np.ndarray:
    """R_z(yaw), yaw [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


PAPER_GRIPS = ((1.769, 2.08, 1.0), (1.769, 1.52, 1.0))
"""The paper's initial end-effector positions [m] (NOTES §6)."""
REACH = 0.35
"""Horizontal distance from an arm's base to its grip point at home [m] (elbow and wrist then near 93°)."""
BAR_MASS = 2.0
"""[kg]"""
PLATE_MASS = 3.0
"""[kg]"""

_PAPER_PLATFORM = (PAPER_GRIPS[0][0] - REACH, 0.5 * (PAPER_GRIPS[0][1] + PAPER_GRIPS[1][1]), 0.0)
_PAPER_MOUNTS = tuple((0.0, grip[1] - _PAPER_PLATFORM[1], 0.0) for grip in PAPER_GRIPS)
SCENE_BAR = SceneLayout("scene_bar", _PAPER_MOUNTS, PAPER_GRIPS, _PAPER_PLATFORM, ObjectSpec("bar", BAR_MASS))
SCENE_FREE = SceneLayout("scene_free", _PAPER_MOUNTS, PAPER_GRIPS, _PAPER_PLATFORM, None)


def make_triangle_layout(mount_radius: float = 0.25) -> SceneLayout:
    """Three arms on the platform top, 120° apart and facing outwards, holding a triangular plate around it at the
    same reach and height as the paper's scene (grip points ``REACH`` beyond the mounts, 1.0 m high)."""
    angles = np.deg2rad([90.0, 210.0, 330.0])
    grip_radius = mount_radius + REACH
    mounts = tuple((mount_radius * np.cos(a), mount_radius * np.sin(a), a) for a in angles)
    grips = tuple((grip_radius * np.cos(a), grip_radius * np.sin(a), 1.0) for a in angles)
    return SceneLayout("scene_plate3", mounts, grips, (0.0, 0.0, 0.0), ObjectSpec("plate", PLATE_MASS))
