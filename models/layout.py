"""What a scene is made of: the arms (an arm model each) and their mounting on the platform, the grip points at
``home``, the carried object. One description per scene: the scene builder (:mod:`models.build`), the simulator and
the design's start (``coopsim.scenario``) all read it, so the coordinates exist once.

``SCENE_BAR`` and ``SCENE_FREE`` are the paper's two-arm scenes (grip points (1.769, 2.08, 1.0) and (1.769, 1.52,
1.0) m, the paper's x0); :func:`make_ring_layout` puts N arms around the platform, facing outwards, holding a plate
whose corners are the grip points (three arms: a triangle; four: a rectangle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsim import paper
from coopsim.checks import check_positive
from coopsim.errors import ConfigError
from models.arms import get_arm
from models.arms.frames import compute_rotation_rpy as compute_urdf_rotation
from models.bases import BASE_FOOTPRINT, check_base_assignment, check_footprints
from models.objects import ObjectSpec, get_object_kind
from models.objects.bar import DEFAULT_MASS as BAR_MASS
from models.objects.box import DEFAULT_MASS as BOX_MASS
from models.objects.plate import DEFAULT_MASS as PLATE_MASS

DOWN_RPY = (0.0, np.pi, 0.0)
"""The default tool orientation at home in the arm's heading frame: pointing down, x back at the base (a pitch of
180° about the heading frame's y axis)."""
SIDE_RPY = (0.0, 0.5 * np.pi, 0.0)
"""A side grasp: the tool pointing forward along the heading, horizontally, its x axis down."""


def compute_rotation_rpy(rpy) -> np.ndarray:
    """R_z(yaw) R_y(pitch) R_x(roll) [rad], with entries below 1e-15 set to 0, so that quarter turns are exact (180°
    about y is diag(−1, 1, −1), not 1.2e-16 off it)."""
    R = compute_urdf_rotation(rpy)
    R[np.abs(R) < 1e-15] = 0.0
    return R


def _check_angles(values, n_arms: int, width: int, name: str, what: str) -> tuple[tuple[float, ...], ...]:
    rows = np.asarray(values, dtype=float)
    if rows.shape != (n_arms, width) or not np.all(np.isfinite(rows)):
        raise ConfigError(f"{name}: expected one finite {what} per arm, shape ({n_arms}, {width}), but received "
                          f"shape {rows.shape}")
    if np.abs(rows).max(initial=0.0) > 2.0 * np.pi + 1e-12:
        raise ConfigError(f"{name}: expected angles within ±360°; received {np.degrees(rows).round(3).tolist()}°")
    return tuple(tuple(float(v) for v in row) for row in rows)


@dataclass(frozen=True)
class SceneLayout:
    """Everything a scene is made from. Mount poses are in the frame of the arm's base; grip points are world
    positions at ``home``, with the platform at ``platform_home`` = (x [m], y [m], yaw [rad]).

    Bases (:mod:`models.bases`): ``bases`` gives each arm's base (0-based) and ``base_homes`` each base's home pose;
    both None (the default, and the stored form of any one-base team) is today's one shared platform at
    ``platform_home``. With B > 1 bases ``platform_home`` is base 0's home (``base_homes[0]``), every base carries
    an arm, and the bases' square footprints (half side ``base_footprint`` [m]) must not overlap at home.

    ``arms``: the arm model of each robot (names of :data:`models.arms.ARMS` or of ``custom_arms``, the scenario's own
    URDF arm tables); ``postures``: the home IK's null-space target per arm [rad] (None: each arm model's own hint).
    Arms of different joint counts may be mixed (the scene keeps each arm's joints; whether the controller can run
    such a team is the impedance layer's matter). ``tool_home_rpy``: per arm the tool's orientation at home in the
    arm's heading frame (the platform's yaw plus the mount's), roll, pitch, yaw about fixed x, y, z [rad]; None: every
    tool down (:data:`DOWN_RPY`); (0, π/2, 0) points it forward, horizontally (a side grasp). ``mount_tilts``: per arm
    the base's roll and pitch on the platform [rad] after its yaw (an arm mounted turned); None: upright.
    """

    name: str
    mounts: tuple[tuple[float, float, float], ...]
    """Per arm: x, y [m] of the arm's base on its platform's top (in that platform's frame), and the arm base's yaw
    [rad] (its forward direction)."""
    grips: tuple[tuple[float, float, float], ...]
    platform_home: tuple[float, float, float]
    obj: ObjectSpec | None = None
    arms: tuple[str, ...] | None = None
    """None: all LWR-like."""
    postures: tuple[tuple[float, ...], ...] | None = None
    tool_home_rpy: tuple[tuple[float, float, float], ...] | None = None
    mount_tilts: tuple[tuple[float, float], ...] | None = None
    custom_arms: tuple = ()
    """:class:`models.arms.urdf_arm.UrdfArmSpec` of the arms the scenario defines itself."""
    bases: tuple[int, ...] | None = None
    """Per arm: the base (0-based) it stands on; None: every arm on base 0, the one platform."""
    base_homes: tuple[tuple[float, float, float], ...] | None = None
    """Per base: its home pose (x [m], y [m], yaw [rad]); None: ``(platform_home,)``, one base."""
    base_footprint: float = BASE_FOOTPRINT
    """Half the side of each base's square footprint [m] when there are several bases (one base is the platform
    box of :mod:`models.build`, whatever this says)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if len(self.mounts) != len(self.grips) or len(self.mounts) < 2:
            raise ConfigError(
                f"layout {self.name!r}: expected one grip point per mount and at least 2 arms, received "
                f"{len(self.mounts)} mounts and {len(self.grips)} grips"
            )
        for field_name, expected in (("mounts", "(x, y, yaw)"), ("grips", "(x, y, z)")):
            values = np.asarray(getattr(self, field_name), dtype=float)
            if values.shape != (self.n_arms, 3) or not np.all(np.isfinite(values)):
                raise ConfigError(
                    f"layout {self.name!r}: {field_name}: expected one finite {expected} per arm, shape "
                    f"({self.n_arms}, 3), but received shape {values.shape}"
                )
            set_(self, field_name, tuple(tuple(float(v) for v in row) for row in values))
        check_grip_spacing(self.grips, self.name)
        if np.shape(self.platform_home) != (3,):
            raise ConfigError(
                f"layout {self.name!r}: platform_home: expected (x, y, yaw) but received "
                f"{self.platform_home!r}"
            )
        set_(self, "platform_home", tuple(float(v) for v in self.platform_home))
        bases, base_homes, platform_home = check_base_assignment(self.bases, self.base_homes, self.platform_home,
                                                                 self.n_arms, f"layout {self.name!r}")
        set_(self, "bases", bases)
        set_(self, "base_homes", base_homes)
        set_(self, "platform_home", platform_home)
        if base_homes is None:
            set_(self, "base_footprint", check_positive(self.base_footprint, f"layout {self.name!r}: "
                                                                             "team.base_footprint"))
        else:
            set_(self, "base_footprint", check_footprints(base_homes, self.base_footprint, f"layout {self.name!r}"))
        custom = tuple(self.custom_arms)
        from models.arms import ARMS  # noqa: PLC0415

        names = [a.name for a in custom]
        clash = sorted({n for n in names if n in ARMS} | {n for n in names if names.count(n) > 1})
        if clash:
            raise ConfigError(f"layout {self.name!r}: arms: the scenario's own arm tables must have new, distinct "
                              f"names; {clash} already name a built-in arm model or another table "
                              f"(built-ins: {', '.join(ARMS)})")
        set_(self, "custom_arms", custom)
        arms = ("lwr",) * self.n_arms if self.arms is None else tuple(self.arms)
        if len(arms) != self.n_arms:
            raise ConfigError(f"layout {self.name!r}: arms: expected one arm model per mount ({self.n_arms}); "
                              f"received {len(arms)}: {list(arms)}")
        models = [get_arm(a, custom) for a in arms]  # raises, listing the arm models, on an unknown name
        set_(self, "arms", arms)
        postures = tuple(m.posture for m in models) if self.postures is None else tuple(
            tuple(float(v) for v in p) for p in self.postures)
        for k, (p, m) in enumerate(zip(postures, models, strict=False)):
            if len(p) != m.n_joints:
                raise ConfigError(f"layout {self.name!r}: postures[{k}]: expected {m.n_joints} joint angles [rad] "
                                  f"for arm model {m.name!r} but received {list(p)}")
        if len(postures) != self.n_arms:
            raise ConfigError(f"layout {self.name!r}: postures: expected one per arm ({self.n_arms}); "
                              f"received {len(postures)}")
        set_(self, "postures", postures)
        where = f"layout {self.name!r}"
        set_(self, "tool_home_rpy", (DOWN_RPY,) * self.n_arms if self.tool_home_rpy is None else
             _check_angles(self.tool_home_rpy, self.n_arms, 3, f"{where}: tool_home_rpy", "(roll, pitch, yaw)"))
        set_(self, "mount_tilts", ((0.0, 0.0),) * self.n_arms if self.mount_tilts is None else
             _check_angles(self.mount_tilts, self.n_arms, 2, f"{where}: mount_tilts", "(roll, pitch)"))
        for k, (roll, pitch) in enumerate(self.mount_tilts):
            if max(abs(roll), abs(pitch)) > 0.5 * np.pi + 1e-12:
                raise ConfigError(f"{where}: mount_tilts[{k}]: an arm mounted on the platform top can be tilted by "
                                  f"at most 90° (on its side); received roll {np.degrees(roll):.1f}°, pitch "
                                  f"{np.degrees(pitch):.1f}°")
        if self.obj is not None:
            get_object_kind(self.obj.kind).check_arm_count(self.n_arms, where)

    @property
    def n_arms(self) -> int:
        """N, the number of arms."""
        return len(self.mounts)

    def arm_model(self, k: int):
        """The :class:`~models.arms.ArmModel` of arm k (0-based)."""
        return get_arm(self.arms[k], self.custom_arms)

    @property
    def joint_counts(self) -> tuple[int, ...]:
        """J_k, the joints of each arm."""
        return tuple(self.arm_model(k).n_joints for k in range(self.n_arms))

    @property
    def n_joints(self) -> int:
        """J, the joints per arm; ConfigError for a team of different joint counts (use :attr:`joint_counts`)."""
        counts = set(self.joint_counts)
        if len(counts) != 1:
            raise ConfigError(f"layout {self.name!r}: the arms have different joint counts {self.joint_counts}; "
                              "there is no one J (use joint_counts)")
        return counts.pop()

    @property
    def n_bases(self) -> int:
        """B, the number of bases (1: the shared platform)."""
        return 1 if self.base_homes is None else len(self.base_homes)

    @property
    def arm_bases(self) -> tuple[int, ...]:
        """(N,) the base (0-based) of each arm; all 0 for one base."""
        return (0,) * self.n_arms if self.bases is None else self.bases

    @property
    def base_poses(self) -> tuple[tuple[float, float, float], ...]:
        """(B,) each base's home pose (x [m], y [m], yaw [rad]); ``(platform_home,)`` for one base."""
        return (self.platform_home,) if self.base_homes is None else self.base_homes

    def arms_of_base(self, b: int) -> tuple[int, ...]:
        """The arms (0-based) mounted on base b, in order."""
        return tuple(k for k, base in enumerate(self.arm_bases) if base == b)

    def compute_heading(self, k: int) -> float:
        """The yaw of arm k's heading frame at home: its base's plus the mount's [rad]."""
        return self.base_poses[self.arm_bases[k]][2] + self.mounts[k][2]

    def tool_rotation_home(self, k: int) -> np.ndarray:
        """R_world_tool of arm k at home: R_z(heading) R(tool_home_rpy[k]); by default the tool points down and its
        x axis back at the arm's base, which is the q = 0 flange frame pitched by 180° about the base's y axis."""
        return rotation_z(self.compute_heading(k)) @ compute_rotation_rpy(self.tool_home_rpy[k])

    def compute_mount_rotation(self, k: int) -> np.ndarray:
        """R_platform_base of arm k: R_z(yaw) R_y(pitch) R_x(roll)."""
        roll, pitch = self.mount_tilts[k]
        return compute_rotation_rpy((roll, pitch, self.mounts[k][2]))


MIN_GRIP_SPACING = 0.05
"""The least distance between two grip points [m]: each arm holds its own point, and the hinged grip bodies of the
scene (cylinders of radius 2.5 cm) would overlap below it."""


def check_grip_spacing(grips, name: str) -> None:
    """ConfigError naming the two ``team.grips`` entries if any two grip points (N, 3) [m] are closer than
    :data:`MIN_GRIP_SPACING`."""
    points = np.asarray(grips, dtype=float)
    i, j = np.triu_indices(len(points), 1)
    gaps = np.linalg.norm(points[i] - points[j], axis=-1)
    k = int(np.argmin(gaps))
    if gaps[k] < MIN_GRIP_SPACING:
        a, b = int(i[k]), int(j[k])
        raise ConfigError(
            f"layout {name!r}: team.grips[{a}] = {points[a].tolist()} and team.grips[{b}] = {points[b].tolist()} "
            f"are {gaps[k]:.3g} m apart; expected grip points at least {MIN_GRIP_SPACING} m apart (each arm "
            "holds its own point)"
        )


def rotation_z(yaw: float) -> np.ndarray:
    """R_z(yaw), yaw [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


PAPER_GRIPS = paper.START_POSITIONS
"""The paper's initial end-effector positions [m] (its x0; ``coopsim.paper``)."""
REACH = 0.35
"""Horizontal distance from an arm's base to its grip point at home [m] (elbow and wrist then near 93°)."""

_PAPER_PLATFORM = (PAPER_GRIPS[0][0] - REACH, 0.5 * (PAPER_GRIPS[0][1] + PAPER_GRIPS[1][1]), 0.0)
_PAPER_MOUNTS = tuple((0.0, grip[1] - _PAPER_PLATFORM[1], 0.0) for grip in PAPER_GRIPS)


def make_paper_layout(name: str, obj: ObjectSpec | None, arm: str = "lwr") -> SceneLayout:
    """The paper's two arms side by side on the platform, grip points at the paper's x0, with ``obj`` or none."""
    return SceneLayout(name, _PAPER_MOUNTS, PAPER_GRIPS, _PAPER_PLATFORM, obj, arms=(arm, arm))


SCENE_BAR = make_paper_layout("scene_paper_bar", ObjectSpec("bar", BAR_MASS))
SCENE_FREE = make_paper_layout("scene_paper_free", None)


def make_ring_layout(name: str, mounts_xy: tuple[tuple[float, float], ...], obj: ObjectSpec | None,
                     platform_home: tuple[float, float, float] = (0.0, 0.0, 0.0), height: float = 1.0,
                     arm: str = "lwr") -> SceneLayout:
    """Arms on the platform top at ``mounts_xy`` [m] (platform frame), each facing outwards (its yaw the direction of
    its mount from the platform's centre), grip points ``REACH`` beyond the mounts at ``height`` [m]: with equal mount
    radii the grip points are the mounts' polygon scaled up (three arms at 120°: a triangle; a rectangle of mounts: a
    rectangle)."""
    x, y, th = platform_home
    c, s = np.cos(th), np.sin(th)
    mounts, grips = [], []
    for mx, my in mounts_xy:
        a = float(np.arctan2(my, mx))
        r = float(np.hypot(mx, my))
        gx, gy = (r + REACH) * np.cos(a), (r + REACH) * np.sin(a)
        mounts.append((float(mx), float(my), a))
        grips.append((x + c * gx - s * gy, y + s * gx + c * gy, height))
    return SceneLayout(name, tuple(mounts), tuple(grips), platform_home, obj, arms=(arm,) * len(mounts))


def make_triangle_layout(mount_radius: float = 0.25) -> SceneLayout:
    """Three arms on the platform top, 120° apart and facing outwards, holding a triangular plate around it at the
    same reach and height as the paper's scene (grip points ``REACH`` beyond the mounts, 1.0 m high)."""
    angles = np.deg2rad([90.0, 210.0, 330.0])
    mounts = tuple((mount_radius * np.cos(a), mount_radius * np.sin(a)) for a in angles)
    return make_ring_layout("scene_three_arm_plate", mounts, ObjectSpec("plate", PLATE_MASS))


def make_rectangle_layout(half_x: float = 0.2, half_y: float = 0.25) -> SceneLayout:
    """Four arms near the platform top's corners (±half_x, ±half_y) [m], facing outwards along their diagonals,
    holding a rectangular plate (grip points ``REACH`` beyond the mounts, 1.0 m high)."""
    mounts = ((half_x, half_y), (-half_x, half_y), (-half_x, -half_y), (half_x, -half_y))
    return make_ring_layout("scene_four_arm_plate", mounts, ObjectSpec("plate", PLATE_MASS))


def make_pair_layout(name: str, obj: ObjectSpec | None, arms: tuple[str, str], reaches: tuple[float, float],
                     height: float = 1.0) -> SceneLayout:
    """The paper's two arms side by side (platform and mount lines as in the paper's layout), grip points on the
    paper's x0 line at ``height`` [m], each arm mounted ``reaches[k]`` [m] behind its grip point: arms of different
    sizes each at their own comfortable reach (the reaches and heights below were chosen by the sweep of
    ``tests/test_models.py``: formation moved ±0.15 m and turned ±22.5°)."""
    mounts = tuple((REACH - r, m[1], m[2]) for r, m in zip(reaches, _PAPER_MOUNTS, strict=True))
    grips = tuple((g[0], g[1], height) for g in PAPER_GRIPS)
    return SceneLayout(name, mounts, grips, _PAPER_PLATFORM, obj, arms=tuple(arms))


UR5_REACH, UR5_HEIGHT = 0.40, 0.80
"""The UR5's grip points [m]: with the tool down at the paper's 1.0 m its shoulder-to-wrist distance (0.76 m) is
nearly its 0.82 m of upper arm and forearm; at 0.8 m, 0.4 m in front, every joint keeps ≥ 70° margin."""
PANDA_REACH_LOW = 0.50
"""The Panda's reach beside a UR5, at the UR5's 0.8 m [m]: the sweep of ``tests/test_models.py`` keeps 26° of joint
margin (0.35 m, its reach at 1.0 m, keeps 9°; 0.6 m lets the smallest Jacobian singular value fall to 0.065)."""
XARM7_REACH = 0.20
"""The xArm7's reach at the paper's 1.0 m [m]: at the LWR's 0.35 m it cannot follow the formation 0.15 m forward."""


def make_box_layout(mount_radius: float = 0.30, half: float = 0.15, height: float = 1.4) -> SceneLayout:
    """Four arms at the platform's sides (± ``mount_radius`` [m] on its x and y axes), facing inwards, their tools
    pointing forward, horizontally (a side grasp), holding a box above the platform's centre by the middles of its
    four side faces (grip points ``half`` [m] from the centre, ``height`` [m] high). Chosen by the sweep of
    ``tests/test_models.py``: at 1.0–1.15 m the LWR's elbow would fold past its 120°."""
    angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    mounts = tuple((mount_radius * np.cos(a), mount_radius * np.sin(a), a + np.pi) for a in angles)
    grips = tuple((half * np.cos(a), half * np.sin(a), height) for a in angles)
    return SceneLayout("scene_four_arm_box", mounts, grips, (0.0, 0.0, 0.0), ObjectSpec("box", BOX_MASS),
                       arms=("lwr",) * 4, tool_home_rpy=(SIDE_RPY,) * 4)


def make_two_base_bar_layout(footprint: float = 0.25) -> SceneLayout:
    """The paper's two arms and bar with each arm on its own base: the bases stand where the paper's arms are mounted
    on its one platform (0.56 m apart, each arm at its base's centre), so that the grip points, the arms' home
    postures and the goal are the paper's. ``footprint``: half side of each square base [m] (0.25: a 6 cm gap)."""
    x, y, yaw = _PAPER_PLATFORM
    homes = tuple((x + mx, y + my, yaw) for mx, my, _ in _PAPER_MOUNTS)
    return SceneLayout("scene_two_base_bar", ((0.0, 0.0, 0.0),) * 2, PAPER_GRIPS, homes[0], ObjectSpec("bar", BAR_MASS),
                       arms=("lwr", "lwr"), bases=(0, 1), base_homes=homes, base_footprint=footprint)


def make_four_base_box_layout(base_radius: float = 0.55, footprint: float = 0.25) -> SceneLayout:
    """``four_arm_box``'s four arms around its box, each on its own base: base k at ``base_radius`` [m] from the box's
    centre, facing it, its arm at the front edge of its square (half side ``footprint`` [m]), so that every arm stands
    exactly where it stands in ``four_arm_box`` (0.30 m from the centre): the same grips, side grasps and postures.
    The nearest corners of neighbouring bases are √2 (``base_radius`` − 2 ``footprint``) = 7 cm apart."""
    box = make_box_layout()
    angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    homes = tuple((base_radius * np.cos(a), base_radius * np.sin(a), a + np.pi) for a in angles)
    offset = base_radius - np.hypot(*box.mounts[0][:2])
    return SceneLayout("scene_four_base_box", ((offset, 0.0, 0.0),) * 4, box.grips, homes[0], box.obj,
                       arms=("lwr",) * 4, tool_home_rpy=box.tool_home_rpy, bases=(0, 1, 2, 3), base_homes=homes,
                       base_footprint=footprint)


SIX_RING_RADIUS = 0.75
"""The hexagonal plate's circumradius [m]: its six corners, the grip points, 0.75 m from its centre (1.5 m across)."""
SIX_RING_MASS = 6.0
"""The hexagonal plate's mass [kg]: 1 kg per arm, as the 3 kg plates of three arms."""


def make_six_base_ring_layout(radius: float = SIX_RING_RADIUS, mass: float = SIX_RING_MASS) -> SceneLayout:
    """Six mobile manipulators around a hexagonal plate of circumradius ``radius`` [m], one arm at the centre of
    each base: base k at ``radius`` + ``REACH`` from the centre at 60° k, facing the centre, its grip point (a corner
    of the plate) ``REACH`` in front of it at 1.0 m with the tool down, the paper's arm-to-grip geometry. Neighbouring
    bases are ``radius`` + ``REACH`` = 1.1 m apart (centre to centre) with the default footprint."""
    angles = np.deg2rad(60.0 * np.arange(6))
    homes = tuple(((radius + REACH) * np.cos(a), (radius + REACH) * np.sin(a), a + np.pi) for a in angles)
    grips = tuple((radius * np.cos(a), radius * np.sin(a), 1.0) for a in angles)
    return SceneLayout("scene_six_base_ring", ((0.0, 0.0, 0.0),) * 6, grips, homes[0], ObjectSpec("plate", mass),
                       arms=("lwr",) * 6, bases=tuple(range(6)), base_homes=homes)


#: scenario name → the layout of its committed scene file ``models/<layout.name>.xml`` (``coopsim.scenario`` holds the
#: scenarios themselves: goal, design weights, gains, run bounds)
BUILT_IN_LAYOUTS: dict[str, SceneLayout] = {
    "paper_bar": SCENE_BAR,
    "paper_free": SCENE_FREE,
    "panda_bar": make_paper_layout("scene_panda_bar", ObjectSpec("bar", BAR_MASS), arm="panda"),
    "three_arm_plate": make_triangle_layout(),
    "four_arm_plate": make_rectangle_layout(),
    "ur5_bar": make_pair_layout("scene_ur5_bar", ObjectSpec("bar", BAR_MASS), ("ur5", "ur5"), (UR5_REACH,) * 2,
                                UR5_HEIGHT),
    "mixed_bar": make_pair_layout("scene_mixed_bar", ObjectSpec("bar", BAR_MASS), ("lwr", "xarm7"),
                                  (REACH, XARM7_REACH)),
    "four_arm_box": make_box_layout(),
    "ur5_panda_bar": make_pair_layout("scene_ur5_panda_bar", ObjectSpec("bar", BAR_MASS), ("ur5", "panda"),
                                      (UR5_REACH, PANDA_REACH_LOW), UR5_HEIGHT),
    "two_base_bar": make_two_base_bar_layout(),
    "four_base_box": make_four_base_box_layout(),
    "six_base_ring": make_six_base_ring_layout(),
}
