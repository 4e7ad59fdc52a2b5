"""What a run records: one list of fields (:data:`RECORD_FIELDS`) drives the loop's row buffer, :class:`RunRecord`,
``run.npz``, the rerun writer's per-row fields and the docs' table of fields (:func:`format_fields_table`).

A field is either *sampled* — at every row the loop copies a live source of the same name (an array view, or a
callable for what must be computed or gathered) — or *derived* after the loop from the sampled rows and the
per-step series (:class:`RecordInputs`). Adding a recorded signal is one :class:`RecordField` entry here (plus, for
a sampled one, its source: a keyword of the loop's :class:`RecordSources` in :meth:`sim.loop._Run._build_stages` —
made from this list, so a sampled field without one is refused by name —, or, for a field an imperfection piece
fills, the piece's declaration: ``record_sources`` of :class:`sim.pieces.Piece`).

Dimensions: T rows, N robots, E formation edges, Q = MuJoCo's nq, J arm joints per robot (the most of any arm in
a team of different joint counts: a shorter arm's row ends in NaN), 3B the x, y, yaw of each of the team's B bases
(flat, base-major: base b at 3b..3b+2; one shared base: 3); "3"/"6" literal sizes.
Units: SI — time [s], positions [m], velocities [m/s], forces [N], torques [N·m], angles [rad].
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coopsim.errors import ShapeError
from sim.forces import compute_edge_axial_force, compute_internal_forces
from sim.impedance.layer import compute_object_force


@dataclass(frozen=True)
class RecordInputs:
    """What derived fields are computed from: the sampled rows (name → (T, ...) array), the row steps ``ks``, the
    step ``dt`` [s], the per-step series at every step taken (``f_axial`` (S, E) [N] and ``distance`` (S, E) [m] of
    the sensors, ``bar_spring`` (S,) the bar's axial spring force [N] or None without a bar), the ``edges`` (E, 2),
    the MuJoCo qpos index of the bases' (x, y, yaw) (3B,), the mass each arm carries beyond its sensor that is not
    the object (tool, grip) (N,) [kg], the scene's gravity (3,) [m/s²] and the base each arm stands on (N,) (None:
    every arm on base 0)."""

    rows: Mapping[str, np.ndarray]
    ks: np.ndarray
    dt: float
    f_axial: np.ndarray
    distance: np.ndarray
    bar_spring: np.ndarray | None
    edges: np.ndarray
    platform_qpos: np.ndarray
    carried_mass: np.ndarray
    gravity: np.ndarray
    arm_base: np.ndarray | None = None


def _axial_true(x: RecordInputs) -> np.ndarray:
    if x.bar_spring is not None:  # the bar: its axial spring-damper, at every step
        return np.repeat(x.bar_spring[x.ks][:, None], len(x.edges), axis=1)
    # no bar: the truth along each edge from the grips' true forces (NaN without an object)
    f_true, xi = derive_internal_true(x), x.rows["xi"]
    i, j = x.edges[:, 0], x.edges[:, 1]
    return compute_edge_axial_force(f_true[:, j] - f_true[:, i], xi[:, j] - xi[:, i])


def _object_force(x: RecordInputs) -> np.ndarray:
    return compute_object_force(x.rows["f_wrist"], x.rows["acc_command"], x.carried_mass, x.gravity)


def _true_positions(x: RecordInputs) -> np.ndarray:
    """ξ_true = T T̂⁻¹ ξ per arm: the controller computed ξ_i with the believed planar pose T̂ = (p̂, θ̂) of arm i's
    base (the kinematics from the base on are the true joints'), so ξ_true = p + R(θ − θ̂)(ξ − p̂) in x, y (z
    unchanged) with the true pose (p, θ) of the same base; rows whose believed poses are the true ones are ξ itself,
    exactly."""
    xi, true, believed = x.rows["xi"], x.rows["q"][:, x.platform_qpos], x.rows["platform_believed"]
    out = xi.copy()
    bases = np.zeros(xi.shape[1], int) if x.arm_base is None else np.asarray(x.arm_base, int)
    for b in range(true.shape[1] // 3):
        t, e = true[:, 3 * b : 3 * b + 3], believed[:, 3 * b : 3 * b + 3]
        rows = np.flatnonzero(np.any(t != e, axis=1))
        arms = np.flatnonzero(bases == b)
        if not rows.size or not arms.size:
            continue
        d = (t[rows, 2] - e[rows, 2])[:, None]
        c, s = np.cos(d), np.sin(d)
        cell = np.ix_(rows, arms)
        rx, ry = xi[..., 0][cell] - e[rows, 0, None], xi[..., 1][cell] - e[rows, 1, None]
        out[..., 0][cell] = t[rows, 0, None] + c * rx - s * ry
        out[..., 1][cell] = t[rows, 1, None] + s * rx + c * ry
    return out


def derive_internal_true(x: RecordInputs) -> np.ndarray:
    f = x.rows["f_object_true"]
    return compute_internal_forces(f) if len(f) else f


@dataclass(frozen=True)
class RecordField:
    """One recorded array: ``name``, ``dims`` (see the module docstring), ``doc`` with units; ``derive`` (None:
    sampled at every row from the loop's source of the same name); ``optional``: records made before the field
    existed lack it (it loads as NaN)."""

    name: str
    dims: tuple[str, ...]
    doc: str
    derive: Callable[[RecordInputs], np.ndarray] | None = None
    optional: bool = False

    @property
    def sampled(self) -> bool:
        return self.derive is None


RECORD_FIELDS: tuple[RecordField, ...] = (
    RecordField("t", ("T",), "time [s]", lambda x: x.ks * x.dt),
    RecordField("xi", ("T", "N", "3"), "grip-point positions ξ_i [m] (world)"),
    RecordField("xi_d", ("T", "N", "3"), "desired positions ξ_d,i [m], integrated by the controller"),
    RecordField("xi_dot", ("T", "N", "3"), "grip-point velocities ξ̇_i [m/s]"),
    RecordField("u", ("T", "N", "6"), "input u_i = [ξ̇_d,i ; f_d,i] [m/s ; N]"),
    RecordField("f_int", ("T", "N", "3"), "internal forces f_int,i from the wrist sensors [N] (world, eq. 6)",
                lambda x: compute_internal_forces(_object_force(x))),
    RecordField("f_axial", ("T", "E"), "internal force along each edge from the sensors [N], + = stretch",
                lambda x: x.f_axial[x.ks].copy()),
    RecordField("f_axial_true", ("T", "E"), "the simulator's ground truth of f_axial [N]: the bar's axial "
                "spring-damper, else from f_int_true; NaN without an object", _axial_true),
    RecordField("f_int_true", ("T", "N", "3"), "ground truth of f_int [N] (world, eq. 6 of the forces the simulator "
                "transmits between grips and object: arm 1's hinge, the others' connects); NaN without an object",
                derive_internal_true, optional=True),
    RecordField("distance", ("T", "E"), "distance ‖ξ_i − ξ_j‖ of each edge [m]", lambda x: x.distance[x.ks].copy()),
    RecordField("q", ("T", "Q"), "MuJoCo qpos"),
    RecordField("tau", ("T", "N", "J"), "arm joint torques after clipping [N·m] (an arm with fewer than J joints: "
                "NaN after its last)"),
    RecordField("platform", ("T", "3B"), "the bases' poses (x [m], y [m], yaw [rad] per base)",
                lambda x: x.rows["q"][:, x.platform_qpos].copy()),
    RecordField("f_wrist", ("T", "N", "3"), "the force each wrist sensor measures (on the tool and all beyond it), "
                "world frame [N], as the controller read it", optional=True),
    RecordField("acc_command", ("T", "N", "3"), "the commanded grip-point acceleration the row's sensor reading "
                "belongs to (the previous step's) [m/s²] (world)", optional=True),
    RecordField("f_object", ("T", "N", "3"), "the force f*_i of each arm on the object from its wrist sensor [N] "
                "(world): f_wrist less what the tool and grip bodies take, m (g − a)", _object_force, optional=True),
    RecordField("f_object_true", ("T", "N", "3"), "the force the simulator transmits from each grip to the object "
                "[N] (world); NaN without an object", optional=True),
    RecordField("sensor_true", ("T", "N", "6"), "each wrist sensor's reading as MuJoCo computed it [N, N·m] (sensor "
                "frame)", optional=True),
    RecordField("sensor_measured", ("T", "N", "6"), "what the controller read of it (noise, bias, filter, delay "
                "applied)", optional=True),
    RecordField("disturbance", ("T", "6"), "the push applied on the object in this row's step: force [N], torque "
                "about its com [N·m] (world)", optional=True),
    RecordField("platform_command", ("T", "3B"), "the velocity sent to each base's servo (after its limits) "
                "[m/s, rad/s]", optional=True),
    RecordField("platform_velocity", ("T", "3B"), "each base's realised velocity [m/s, rad/s]", optional=True),
    RecordField("platform_believed", ("T", "3B"), "the bases' poses the controller read (x [m], y [m], yaw [rad]): "
                "``platform`` itself unless an odometry error acts (imperfections.odometry)", optional=True),
    RecordField("xi_true", ("T", "N", "3"), "the grip points' true positions [m] (world): ``xi`` is where the "
                "controller believes them, from the believed platform pose; the same unless an odometry error acts",
                _true_positions, optional=True),
    RecordField("grip_slip", ("T", "N"), "each grip's distance slid along the bar [m] (+ from grip 1 towards grip 2; "
                "imperfections.grasp), 0 for a perfect grasp, NaN without an object", optional=True),
)
FIELDS_BY_NAME: Mapping[str, RecordField] = {f.name: f for f in RECORD_FIELDS}
SAMPLED_FIELDS = tuple(f for f in RECORD_FIELDS if f.sampled)
"""The fields the loop copies at every row, in the row buffer's order."""


@dataclass(frozen=True)
class RecordPlot:
    """A per-edge time series the rerun recording plots, at ``plots/<name>/edge_<k>``: ``name`` is a (T, E) field
    of :data:`RECORD_FIELDS` or a (T, E) property of :class:`RunRecord` (``formation_error``); ``label`` its legend
    name (followed by the edge's robots); ``view`` the title of the time-series view it is drawn in (plots of one
    view share it)."""

    name: str
    label: str
    view: str


RECORD_PLOTS: tuple[RecordPlot, ...] = (
    RecordPlot("distance", "distance", "distance ‖ξ_i − ξ_j‖ [m]"),
    RecordPlot("formation_error", "formation_error", "formation error d − d₀ [m]"),
    RecordPlot("f_axial", "sensors", "internal force along each edge [N] (+ stretch)"),
    RecordPlot("f_axial_true", "truth", "internal force along each edge [N] (+ stretch)"),
)
"""What ``run.rrd`` plots over time (:func:`sim.record.write_run_rrd`) and its blueprint's time-series views
(:func:`sim.record.rrd_blueprint.make_run_blueprint`): adding a plot of a (T, E) field is one entry here."""


RecordSources = dataclasses.make_dataclass(
    "RecordSources",
    [(f.name, "np.ndarray | Callable[[], np.ndarray]") for f in SAMPLED_FIELDS],
    frozen=True, kw_only=True,
    namespace={"__doc__": "What the loop's row buffer reads at every row: one live source per sampled field of "
                          ":data:`RECORD_FIELDS` (made from that list, so a field without a source is a TypeError "
                          "naming it): an array view of the value, or a callable returning it for what must be "
                          "computed or gathered at the row.",
               "__module__": __name__},
)


def field_shape(f: RecordField, sizes: Mapping[str, int]) -> tuple[int, ...]:
    """The shape of field ``f`` for the dimension sizes ``sizes`` (T, N, E, Q, J, 3B; 3B defaults to 3: one base)."""
    if "3B" not in sizes:
        sizes = {**sizes, "3B": 3}
    return tuple(int(d) if d.isdigit() else int(sizes[d]) for d in f.dims)


def _check_record(self) -> None:
    sizes = {"T": self.t.shape[0], "N": self.xi.shape[1], "E": self.edges.shape[0], "Q": self.q.shape[1],
             "J": self.tau.shape[2], "3B": self.platform.shape[1]}
    if self.platform.shape[1] % 3 or not self.platform.shape[1]:
        raise ShapeError(f"RunRecord.platform must have shape (T, 3B), 3 per base; received {self.platform.shape}")
    for f in RECORD_FIELDS:
        if getattr(self, f.name) is None:  # absent (an older record): NaN of the field's shape
            object.__setattr__(self, f.name, np.full(field_shape(f, sizes), np.nan))
    for f in RECORD_FIELDS:
        expected, got = field_shape(f, sizes), getattr(self, f.name).shape
        if got != expected:
            raise ShapeError(f"RunRecord.{f.name} must have shape {expected} {f.dims}; received {got}")


def _formation_error(self) -> np.ndarray:
    """distance − rest length per edge [m], shape (T, E)."""
    return self.distance - self.rest_length


RunRecord = dataclasses.make_dataclass(
    "RunRecord",
    [(f.name, np.ndarray) for f in RECORD_FIELDS if not f.optional]
    + [("edges", np.ndarray), ("rest_length", np.ndarray)]
    + [(f.name, np.ndarray | None, dataclasses.field(default=None)) for f in RECORD_FIELDS if f.optional],
    frozen=True,
    namespace={"__post_init__": _check_record, "formation_error": property(_formation_error),
               "__doc__": "The recorded arrays of one run, one per :data:`RECORD_FIELDS` entry (made from that list), "
                          "and its formation ``edges`` (E, 2) and ``rest_length`` (E,) [m] (distances at t0).",
               "__module__": __name__},
)


def assemble_record(rows: Mapping[str, np.ndarray], hist: np.ndarray, spring: np.ndarray, *, dt: float,
                    edges: np.ndarray, bar: bool, platform_qpos: np.ndarray, carried_mass: np.ndarray,
                    gravity: np.ndarray, arm_base: np.ndarray | None = None,
                    ) -> tuple[RunRecord, np.ndarray, np.ndarray, np.ndarray]:
    """A run's :class:`RunRecord` from what the loop kept: the sampled ``rows`` (field → (T, ...), ``k`` the steps),
    the per-step ``hist`` (S, 6 E: each edge's force difference f*_j − f*_i [N] and vector ξ_j − ξ_i [m]) and the
    bar's axial spring ``spring`` (S,) [N] as −qfrc_passive (used when ``bar``), the scene's ``gravity`` (3,)
    [m/s²], the bases' qpos indices ``platform_qpos`` (3B,) and each arm's base ``arm_base`` (N,) (None: one base).
    Returns (record, the axial force
    along each edge at every step (S, E) [N], each edge's length at every step (S, E) [m], the true axial force at
    every step (S,) [N]); the rest length is each edge's length at the first step."""
    edges = np.asarray(edges)
    h = hist.reshape(-1, len(edges), 6)
    dist = np.linalg.norm(h[:, :, 3:], axis=2)
    f_axial = compute_edge_axial_force(h[:, :, :3], h[:, :, 3:])
    f_true = -spring
    inputs = RecordInputs(rows=rows, ks=rows["k"], dt=dt, f_axial=f_axial, distance=dist,
                          bar_spring=f_true if bar else None, edges=edges, platform_qpos=np.asarray(platform_qpos),
                          carried_mass=np.asarray(carried_mass), gravity=np.asarray(gravity, float),
                          arm_base=None if arm_base is None else np.asarray(arm_base, int))
    values = {f.name: rows[f.name] if f.sampled else f.derive(inputs) for f in RECORD_FIELDS}
    return RunRecord(**values, edges=edges, rest_length=dist[0].copy()), f_axial, dist, f_true


def format_fields_table() -> str:
    """The docs' table of the recorded fields (Markdown), made from :data:`RECORD_FIELDS`."""
    lines = ["| field | shape | what |", "|---|---|---|"]
    lines += [f"| `{f.name}` | ({', '.join(f.dims)}) | {f.doc}{'' if f.sampled else ' (derived)'} |"
              for f in RECORD_FIELDS]
    lines += ["| `edges` | (E, 2) | the formation edges (robot pairs) |",
              "| `rest_length` | (E,) | each edge's length at t0 [m] |"]
    return "\n".join(lines) + "\n"


def _check_plots() -> None:
    by_name = {f.name: f for f in RECORD_FIELDS}
    for plot in RECORD_PLOTS:
        f = by_name.get(plot.name)
        if f is None and not isinstance(getattr(RunRecord, plot.name, None), property):
            raise ShapeError(f"RECORD_PLOTS: {plot.name!r} is neither a field of RECORD_FIELDS nor a RunRecord "
                             f"property; fields: {', '.join(by_name)}")
        if f is not None and f.dims != ("T", "E"):
            raise ShapeError(f"RECORD_PLOTS: {plot.name!r} must be a (T, E) field; it is {f.dims}")


_check_plots()


def format_plots_table() -> str:
    """The docs' table of what ``run.rrd`` plots over time (Markdown), made from :data:`RECORD_PLOTS`."""
    lines = ["| entity | shows | legend | view |", "|---|---|---|---|"]
    lines += [f"| `plots/{p.name}/edge_<k>` | `{p.name}` | {p.label} i–j | {p.view} |" for p in RECORD_PLOTS]
    return "\n".join(lines) + "\n"


GENERATED_TABLES = {"fields": format_fields_table, "plots": format_plots_table}
"""The tables of docs/record.md made from this module: marker name → its maker (``<!-- name:start -->`` …
``<!-- name:end -->``)."""


def write_record_docs(path: str | Path) -> bool:
    """Rewrite the generated tables of ``path`` (docs/record.md) between their markers, atomically; True if
    anything changed. ConfigError names a marker that is missing."""
    from coopsim.atomic import write_text_atomic
    from coopsim.errors import ConfigError

    path = Path(path)
    text = old = path.read_text()
    for name, make in GENERATED_TABLES.items():
        start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        if start not in text or end not in text:
            raise ConfigError(f"{path}: no {start} … {end} markers for the generated {name} table")
        head, rest = text.split(start, 1)
        text = head + start + "\n" + make() + end + rest.split(end, 1)[1]
    if text != old:
        write_text_atomic(path, text)
    return text != old


if __name__ == "__main__":  # python -m sim.record.schema: regenerate docs/record.md's tables
    _docs = Path(__file__).resolve().parents[2] / "docs" / "record.md"
    print(f"{_docs}: {'updated' if write_record_docs(_docs) else 'up to date'}")
