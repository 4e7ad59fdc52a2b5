"""The compiled control stage's workspace: one numba structref (:class:`ControlArrays`) holding what the observation is
filled from, the observation itself and the kernel's output — so that each compiled call of an update takes one
argument instead of twenty (numba unboxes every array argument at every call: its cost, docs/speed.md).

Fields (:data:`FIELDS`): what :func:`sim.observation.fill_observation` reads — the impedance layer's live views
(``xi_d``, ``xi``, ``xi_dot`` (N, 3), ``R`` (N, 3, 3), ``acc`` (N, 3), ``sens`` (N, 6): the readings the controller
is given), the sensor map ``wrench_map`` (N, 6, 6), ``carried`` (N,) [kg], ``gravity`` (3,) [m/s²], ``edges``
(E, 2), MuJoCo's ``qpos``, ``qvel`` and the bases' indices ``pose_idx``, ``vel_idx`` (3B,); the observation a
kernel reads, :class:`controller.team.TeamObservation`'s arrays under their names — ``x`` (N, 9), ``wrench`` (N, 6),
``f_int`` (N, 3), ``f_edge`` (E,), ``platform_pose`` (3B,), ``platform_velocity`` (3B,) —; ``u`` (N, 6), which the
kernel writes, and ``u_in``, the layer's external input it is copied into (:func:`accept_control_input`).

A kernel reads ``obs.x`` … and writes ``obs.u``; the other fields are the stage's (:mod:`controller.compiled`).
"""

from __future__ import annotations

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref

from sim.observation import accept_input, fill_observation

_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_I1 = types.int64[::1]
_I2 = types.int64[:, ::1]
_FA2 = types.Array(types.float64, 2, "A")
_FA3 = types.Array(types.float64, 3, "A")

#: the workspace's fields: name → numba type (one concrete type: one signature of every kernel for every team)
FIELDS = {
    "xi_d": _FA2, "xi": _FA2, "xi_dot": _FA2, "R": _FA3, "acc": _FA2, "wrench_map": _FA3, "sens": _FA2,
    "carried": _F1, "gravity": _F1, "edges": _I2, "qpos": _F1, "qvel": _F1, "pose_idx": _I1, "vel_idx": _I1,
    "x": _F2, "wrench": _F2, "f_int": _F2, "f_edge": _F1, "platform_pose": _F1, "platform_velocity": _F1,
    "u": _F2, "u_in": _FA2,
}
#: the fields a caller gives as they are (live views, read or written at every update); the others are copied once
LIVE = ("xi_d", "xi", "xi_dot", "R", "acc", "sens", "qpos", "qvel", "x", "wrench", "f_int", "f_edge", "platform_pose",
        "platform_velocity", "u", "u_in")


@structref.register
class ControlArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class ControlArrays(structref.StructRefProxy):
    """The compiled control stage's named arrays (the fields of :data:`FIELDS`), as the kernels see them."""


structref.define_boxing(ControlArraysType, ControlArrays)
CONTROL_ARRAYS = ControlArraysType(list(FIELDS.items()))


@numba.njit(cache=True)
def _new_control_arrays(xi_d, xi, xi_dot, R, acc, wrench_map, sens, carried, gravity, edges, qpos, qvel, pose_idx,
                        vel_idx, x, wrench, f_int, f_edge, platform_pose, platform_velocity, u, u_in):
    s = structref.new(CONTROL_ARRAYS)
    s.xi_d, s.xi, s.xi_dot, s.R, s.acc, s.wrench_map, s.sens = xi_d, xi, xi_dot, R, acc, wrench_map, sens
    s.carried, s.gravity, s.edges, s.qpos, s.qvel, s.pose_idx, s.vel_idx = (carried, gravity, edges, qpos, qvel,
                                                                             pose_idx, vel_idx)
    s.x, s.wrench, s.f_int, s.f_edge = x, wrench, f_int, f_edge
    s.platform_pose, s.platform_velocity, s.u, s.u_in = platform_pose, platform_velocity, u, u_in
    return s


def new_control_arrays(**fields) -> ControlArrays:
    """A :class:`ControlArrays` from its fields by name: the :data:`LIVE` ones as given (views the workspace reads),
    the others copied (contiguous, writeable); ``x`` … ``u`` may be left out (zeros of their shapes, from ``xi``'s N,
    ``edges``' E and ``pose_idx``'s 3B). A missing or unknown name raises TypeError."""
    n, n_edges, n_pose = np.shape(fields["xi"])[0], np.shape(fields["edges"])[0], np.size(fields["pose_idx"])
    outputs = {"x": (n, 9), "wrench": (n, 6), "f_int": (n, 3), "f_edge": (n_edges,), "platform_pose": (n_pose,),
               "platform_velocity": (n_pose,), "u": (n, 6)}
    for name, shape in outputs.items():
        fields.setdefault(name, np.zeros(shape))
    missing, unknown = set(FIELDS) - set(fields), set(fields) - set(FIELDS)
    if missing or unknown:
        raise TypeError(f"new_control_arrays needs exactly the fields of control_arrays.FIELDS; missing "
                        f"{sorted(missing)}, unknown {sorted(unknown)}")
    dtypes = {"edges": np.int64, "pose_idx": np.int64, "vel_idx": np.int64}
    given = {name: value if name in LIVE else np.array(value, dtypes.get(name, np.float64), order="C")
             for name, value in fields.items()}
    return _new_control_arrays(**given)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def fill_control_arrays(s):
    """The observation's fields from this step's state (:func:`sim.observation.fill_observation`)."""
    fill_observation(s.xi_d, s.xi, s.xi_dot, s.R, s.acc, s.wrench_map, s.sens, s.carried, s.gravity, s.edges,
                     s.qpos, s.qvel, s.pose_idx, s.vel_idx, s.x, s.wrench, s.f_int, s.f_edge, s.platform_pose,
                     s.platform_velocity)


@numba.njit(cache=True, nogil=True)
def accept_control_input(s) -> bool:
    """u_in ← u; False if an entry is not finite (:func:`sim.observation.accept_input`)."""
    return accept_input(s.u, s.u_in)
