"""Which arm stands on which base, and where the bases are at home: the checks of a team's ``bases``,
``base_homes`` and ``base_footprint`` (:class:`models.layout.SceneLayout`), one place for their errors.

A team has B ≥ 1 holonomic bases. ``bases[k]`` is the base (0-based) arm k is mounted on and ``base_homes[b]`` the
home pose (x [m], y [m], yaw [rad]) of base b. One base is today's shared platform: then both fields are None and
the platform's home is the layout's ``platform_home`` (a one-base team given explicitly, ``bases = (0, 0)``, is
stored in that form, so that it equals the built-in it describes). With B > 1 every base must carry an arm, and two
bases whose square footprints (half side ``base_footprint`` [m], turned by their yaws) overlap at home are refused.
"""

from __future__ import annotations

import itertools

import numpy as np

from coopsim.checks import check_positive
from coopsim.errors import ConfigError

BASE_FOOTPRINT = 0.30
"""Half the side of a base's square footprint [m]: the shared platform's half width (``models.build``'s platform box
is 0.60 m × 0.90 m)."""


def check_base_assignment(
    bases, base_homes, platform_home: tuple[float, float, float], n_arms: int, where: str
) -> tuple[tuple[int, ...] | None, tuple[tuple[float, float, float], ...] | None, tuple[float, float, float]]:
    """(bases, base_homes, platform_home) checked and in their stored form: (None, None, platform_home) for one base
    (its pose ``base_homes[0]`` if that was given), else the index tuple (N,), the pose tuple (B,) and base 0's pose.
    ConfigError naming ``team.bases`` or ``team.base_homes`` for an arm on no base, a base index that does not exist
    or a base that carries no arm."""
    homes = None
    if base_homes is not None:
        try:
            rows = np.asarray(base_homes, dtype=float)
        except (TypeError, ValueError):
            rows = np.zeros((0,))
        if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) < 1 or not np.all(np.isfinite(rows)):
            raise ConfigError(
                f"{where}: team.base_homes: expected one finite (x [m], y [m], yaw) per base, shape "
                f"(B, 3) with B >= 1; received {base_homes!r}"
            )
        homes = tuple(tuple(float(v) for v in row) for row in rows)
    n_bases = 1 if homes is None else len(homes)
    if bases is None:
        if n_bases > 1:
            raise ConfigError(
                f"{where}: team.bases: expected the base of each arm ({n_arms} indices 0..{n_bases - 1}) "
                f"for the {n_bases} bases of team.base_homes; received none"
            )
        return None, None, platform_home if homes is None else homes[0]
    indices = list(bases)
    if len(indices) != n_arms:
        raise ConfigError(
            f"{where}: team.bases: expected one base index per arm ({n_arms}), so that no arm is on no "
            f"base; received {len(indices)}: {indices}"
        )
    for k, b in enumerate(indices):
        if isinstance(b, bool) or not isinstance(b, int | np.integer) or not 0 <= b < n_bases:
            have = (
                "one base (team.base_homes not given: the platform at platform_home), so every index is 0"
                if homes is None
                else f"{n_bases} bases in team.base_homes, indices 0..{n_bases - 1}"
            )
            raise ConfigError(
                f"{where}: team.bases[{k}] = {b!r}: no such base; expected a base index of an existing "
                f"base ({have}); received {indices}"
            )
    idle = sorted(set(range(n_bases)) - {int(b) for b in indices})
    if idle:
        raise ConfigError(
            f"{where}: team.bases: base(s) {idle} of the {n_bases} in team.base_homes carry no arm; "
            f"expected every base 0..{n_bases - 1} to carry at least one; received {indices}"
        )
    if n_bases == 1:
        return None, None, platform_home if homes is None else homes[0]
    return tuple(int(b) for b in indices), homes, homes[0]


def check_footprints(base_homes: tuple[tuple[float, float, float], ...], footprint, where: str) -> float:
    """``footprint`` [m] checked (> 0); ConfigError naming both bases if two square footprints of half side
    ``footprint``, centred at the bases' home (x, y) and turned by their yaws, overlap (touching is allowed)."""
    half = check_positive(footprint, f"{where}: team.base_footprint")
    for a, b in itertools.combinations(range(len(base_homes)), 2):
        if do_squares_overlap(base_homes[a], base_homes[b], half):
            pa, pb = np.asarray(base_homes[a][:2]), np.asarray(base_homes[b][:2])
            raise ConfigError(
                f"{where}: team.base_homes: bases {a} and {b}, at ({pa[0]:.4g}, {pa[1]:.4g}) m and "
                f"({pb[0]:.4g}, {pb[1]:.4g}) m, are {np.linalg.norm(pb - pa):.4g} m apart and their square "
                f"footprints (half side team.base_footprint = {half:g} m, turned by their yaws) overlap; expected "
                f"bases apart by at least {2 * half:g} m side by side ({2 * half * np.sqrt(2):.4g} m corner to "
                "corner)"
            )
    return half


def do_squares_overlap(pose_a, pose_b, half: float) -> bool:
    """Whether two squares of half side ``half`` [m] at poses (x [m], y [m], yaw [rad]) overlap: separating axes,
    each square's two edge normals; overlap if on every axis the centres' distance is below the sum of the
    projected half widths h (|cos φ| + |sin φ|), φ the angle between the axis and that square's edges."""
    d = np.asarray(pose_b[:2], dtype=float) - np.asarray(pose_a[:2], dtype=float)
    for angle in (pose_a[2], pose_a[2] + 0.5 * np.pi, pose_b[2], pose_b[2] + 0.5 * np.pi):
        axis = np.array([np.cos(angle), np.sin(angle)])
        reach = sum(
            half * (abs(np.cos(angle - yaw)) + abs(np.sin(angle - yaw))) for yaw in (pose_a[2], pose_b[2])
        )
        if abs(float(d @ axis)) >= reach - 1e-12:
            return False
    return True
