"""Each robot's own localisation (coopsim.scenario.localisation, sim.pieces.localisation): the compiled kernel against
its plain-float twin (the same bits), the calibration offset's belief/truth split in the loop, the fix's rate and
latency, the odometry's drift per base, the generator shared with Python's draws, determinism, bad input."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from helpers import make_zero_gain_design

from controller.config import preset
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import apply_overrides, build_scenario, load_scenario
from coopsim.scenario.imperfections import Imperfections, build_imperfections
from coopsim.scenario.localisation import Localisation, Odometry, list_base_localisations
from sim.loop import run_simulation
from sim.pieces.compiled_rng import bit_generator, read_generator_addresses, standard_normal, uniform
from sim.pieces.cpython_math import python_hypot
from sim.pieces.localisation import LocalisationPiece

DT = 1e-3


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


@pytest.fixture(scope="module")
def zero(design):
    """The fast design with both gains zero: u = 0, ξ_d stays where it starts (the team holds still)."""
    return make_zero_gain_design(design)


# --- the plain-float twin of the kernel -----------------------------------------------------------------------------
class TwinLocalisation:
    """The kernel's equations (coopsim.scenario.localisation.Localisation) in plain Python floats, base after base,
    drawing from the generator's own methods: the readable reference of sim.pieces.localisation.localise."""

    def __init__(self, specs, rng):
        self.specs, self.rng, self.k = specs, rng, 0
        self.true = [None] * len(specs)
        self.est = [None] * len(specs)
        self.yaw_error = [0.0] * len(specs)
        self.ring = [{} for _ in specs]

    def sense_state(self, q, v):
        rng = self.rng
        for b, sp in enumerate(self.specs):
            i = slice(3 * b, 3 * b + 3)
            x, y, th = (float(a) for a in q[i])
            if self.true[b] is None:
                self.true[b], self.est[b] = (x, y, th), [x, y, th]
            px, py, pth = self.true[b]
            e = self.est[b]
            c, s = math.cos(pth), math.sin(pth)
            bx, by = c * (x - px) + s * (y - py), -s * (x - px) + c * (y - py)
            dist, dth = math.hypot(bx, by), th - pth
            scale = 1.0 + sp.drift_per_metre
            bx, by = scale * bx, scale * by
            if sp.random_walk_per_metre and dist > 0.0:
                sd = sp.random_walk_per_metre * math.sqrt(dist)
                bx += rng.standard_normal() * sd
                by += rng.standard_normal() * sd
            dth_hat = (1.0 + sp.drift_per_radian) * dth + sp.yaw_drift_per_metre * dist
            if sp.random_walk_per_radian and dth:
                dth_hat += rng.standard_normal() * sp.random_walk_per_radian * math.sqrt(abs(dth))
            ce, se = math.cos(e[2]), math.sin(e[2])
            e[0] += ce * bx - se * by
            e[1] += se * bx + ce * by
            e[2] += dth_hat
            self.true[b] = (x, y, th)
            if sp.fix_rate:
                period, latency = sp.count_fix_steps(DT)
                self.ring[b][self.k] = (x, y, th)
                j = self.k - latency
                if j >= 0 and j % period == 0:
                    fx, fy, fth = self.ring[b][j]
                    if sp.fix_noise_position:
                        fx += rng.standard_normal() * sp.fix_noise_position
                        fy += rng.standard_normal() * sp.fix_noise_position
                    if sp.fix_noise_yaw:
                        fth += rng.standard_normal() * sp.fix_noise_yaw
                    e[:] = fx, fy, fth
            ce, se = math.cos(e[2]), math.sin(e[2])
            ox, oy, oth = sp.calibration_offset
            r = list(e)
            if any(sp.calibration_offset):
                r = [e[0] + (ce * ox - se * oy), e[1] + (se * ox + ce * oy), e[2] + oth]
            if sp.noise_position:
                r[0] += rng.standard_normal() * sp.noise_position
                r[1] += rng.standard_normal() * sp.noise_position
            if sp.noise_yaw:
                r[2] += rng.standard_normal() * sp.noise_yaw
            vx, vy, vth = (float(a) for a in v[i])
            c, s = math.cos(th), math.sin(th)
            ux, uy = scale * (c * vx + s * vy), scale * (-s * vx + c * vy)
            w = (1.0 + sp.drift_per_radian) * vth + sp.yaw_drift_per_metre * math.hypot(vx, vy)
            if any(sp.calibration_offset):
                ux, uy = ux - w * oy, uy + w * ox
            q[i] = r
            v[i] = ce * ux - se * uy, se * ux + ce * uy, w
            self.yaw_error[b] = th - r[2]
        self.k += 1

    def command(self, computed, applied):
        for b, err in enumerate(self.yaw_error):
            c, s = math.cos(err), math.sin(err)
            cx, cy, cth = (float(a) for a in computed[3 * b : 3 * b + 3])
            applied[3 * b : 3 * b + 3] = c * cx - s * cy, s * cx + c * cy, cth


def _path(n_bases: int, steps: int, seed: int = 0) -> np.ndarray:
    """(steps, 3B) true base poses: a random walk of ~1 mm and ~1 mrad per step, standing still every 7th step."""
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.standard_normal((steps, 3 * n_bases)) * 1e-3, axis=0)
    still = np.arange(7, steps, 7)
    path[still] = path[still - 1]
    return path


def _drive(piece, path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feed ``path`` (S, 3B) through ``piece`` (velocities by differences) and a command of 3× the pose: the
    readings (S, 3B), the believed velocities (S, 3B) and the turned commands (S, 3B)."""
    out, vel, cmd = (np.empty_like(path) for _ in range(3))
    q, v, applied = (np.zeros(path.shape[1]) for _ in range(3))
    for k, pose in enumerate(path):
        q[:] = pose
        v[:] = (pose - path[k - 1]) / DT if k else 0.0
        piece.sense_state(q, v)
        piece.command(3.0 * pose, applied)
        out[k], vel[k], cmd[k] = q, v, applied
    return out, vel, cmd


EVERYTHING = Localisation(calibration_offset=(0.01, -0.02, 0.003), drift_per_metre=0.02, drift_per_radian=-0.03,
                          yaw_drift_per_metre=0.01, random_walk_per_metre=0.002, random_walk_per_radian=0.001,
                          noise_position=0.001, noise_yaw=0.001, fix_rate=250.0, fix_latency=0.003,
                          fix_noise_position=0.0005, fix_noise_yaw=0.0002)


@pytest.mark.parametrize("specs", [
    (EVERYTHING,),
    (EVERYTHING, Localisation(drift_per_metre=0.05, fix_rate=100.0)),
    (Localisation(noise_yaw=0.01), Localisation(calibration_offset=(0.0, 0.0, 0.02)), EVERYTHING),
    (Odometry(drift_per_metre=0.02, random_walk_per_metre=0.002, noise_position=0.001).to_localisation(),),
])
def test_the_kernel_is_its_plain_float_twin_bit_for_bit(specs):
    """Every base's readings, velocities and turned commands over 3000 steps of a random path, and the generator's
    state after them, equal the twin's exactly (same operations, same draws in the same order)."""
    path = _path(len(specs), 3000)
    idx = np.arange(3 * len(specs))
    piece = LocalisationPiece(specs, idx, np.random.default_rng(7), DT)
    twin = TwinLocalisation(specs, np.random.default_rng(7))
    for a, b in zip(_drive(piece, path), _drive(twin, path), strict=True):
        np.testing.assert_array_equal(a, b)
    assert piece.rng.standard_normal() == twin.rng.standard_normal()
    np.testing.assert_array_equal(piece.reading, _drive(TwinLocalisation(specs, np.random.default_rng(7)),
                                                        path)[0][-1])


def test_each_bases_calibration_error_is_drawn_once_from_the_runs_generator():
    """600 bases with a calibration error of σ 5 mm per axis and 2 mrad: the offsets are the generator's next draws
    (dx, dy, dyaw base after base, added to calibration_offset), of that σ (within 10 %); then the kernel is its twin
    with those offsets, bit for bit, the generator continuing from there."""
    spec = Localisation(calibration_offset=(0.01, 0.0, 0.0), calibration_error_position=0.005,
                        calibration_error_yaw=0.002, noise_position=0.001)
    piece = LocalisationPiece(spec, np.arange(3 * 600), np.random.default_rng(2))
    draws = np.random.default_rng(2).standard_normal((600, 3)) * [0.005, 0.005, 0.002]
    np.testing.assert_array_equal(piece.calibration, draws + [0.01, 0.0, 0.0])
    np.testing.assert_allclose(draws.std(axis=0), [0.005, 0.005, 0.002], rtol=0.1)
    twin_rng = copy.deepcopy(piece.rng)
    fixed = [dataclasses.replace(spec, calibration_offset=tuple(c), calibration_error_position=0.0,
                                 calibration_error_yaw=0.0) for c in piece.calibration]
    path = _path(600, 50, seed=8)
    for a, b in zip(_drive(piece, path), _drive(TwinLocalisation(fixed, twin_rng), path), strict=True):
        np.testing.assert_array_equal(a, b)


def test_python_hypot_is_cpythons_to_the_last_bit():
    """The kernel's hypot against math.hypot on 400,000 pairs over 20 decades, zeros, infinities and NaN: equal
    (numba's own math.hypot differs in the last bit for ~0.5 % of these)."""
    rng = np.random.default_rng(1)
    for scale in (1e-12, 1e-6, 1e-3, 1.0, 1e3, 1e8):
        a = rng.standard_normal(70_000) * scale
        b = rng.standard_normal(70_000) * scale * rng.uniform(0.0, 3.0, 70_000)
        b[:50], a[50:100] = 0.0, -0.0
        got = np.array([python_hypot(x, y) for x, y in zip(a, b, strict=True)])
        np.testing.assert_array_equal(got, [math.hypot(x, y) for x, y in zip(a, b, strict=True)])
    assert python_hypot(math.inf, math.nan) == math.inf and math.isnan(python_hypot(math.nan, 1.0))
    assert python_hypot(0.0, 0.0) == 0.0 and python_hypot(3.0, 4.0) == 5.0


def test_compiled_draws_are_the_generators_own_interleaved_with_python():
    """A kernel drawing through the generator's addresses continues the generator's stream: its normals and
    uniforms, interleaved with the generator's own methods, are those of a twin generator, in order."""
    import numba

    @numba.njit
    def draw(addresses, out):
        gen = bit_generator(addresses)
        out[0], out[1], out[2] = standard_normal(gen), uniform(gen), standard_normal(gen)

    rng, twin = np.random.default_rng(11), np.random.default_rng(11)
    addresses, out = read_generator_addresses(rng), np.zeros(3)
    got, want = [], []
    for _ in range(200):
        draw(addresses, out)
        got += [*out, rng.standard_normal(), rng.random()]
        want += [twin.standard_normal(), twin.random(), twin.standard_normal(), twin.standard_normal(), twin.random()]
    assert got == want
    with pytest.raises(TypeError, match="expected a numpy.random.Generator; received RandomState"):
        read_generator_addresses(np.random.RandomState(0))


# --- what each part does -------------------------------------------------------------------------------------------
def test_the_fix_resets_the_belief_to_the_true_pose_of_its_latency_ago():
    """A fix every 4 steps (250 Hz) arriving 3 steps (3 ms) late, over an odometry that drifts 5 %/m: right after
    each fix the reading is the true pose of 3 steps ago exactly (no noise: 0 error), between fixes the odometry
    runs on from it; with fix noise σ the error right after a fix has that σ (1000 fixes: within 10 %) and no mean
    (within 4 σ/√n)."""
    path = _path(1, 4000, seed=3)
    spec = Localisation(drift_per_metre=0.05, fix_rate=250.0, fix_latency=0.003)
    out = _drive(LocalisationPiece(spec, np.arange(3), np.random.default_rng(0), DT), path)[0]
    fixes = np.arange(3, 4000, 4)
    np.testing.assert_array_equal(out[fixes], path[fixes - 3])
    between = np.setdiff1d(np.arange(3, 4000), fixes)
    assert np.all(np.abs(out[between] - path[between - 3]).max(axis=1) > 0)  # the odometry moved on
    line = np.stack([np.arange(4000) * 1e-3, np.zeros(4000), np.zeros(4000)], axis=1)  # 4 m at 1 mm per step
    fixed = _drive(LocalisationPiece(spec, np.arange(3), np.random.default_rng(0), DT), line)[0]
    drifting = _drive(LocalisationPiece(Localisation(drift_per_metre=0.05), np.arange(3),
                                        np.random.default_rng(0)), line)[0]
    assert np.abs(drifting - line).max() == pytest.approx(0.05 * 3.999, rel=1e-9)  # the odometry alone: 5 % of 4 m
    # with the fix: at most the 3 steps of its latency behind (the odometry, 5 % long, gains a little until the next)
    assert np.abs(fixed - line).max() <= 3e-3 + 1e-12
    noisy = Localisation(fix_rate=250.0, fix_latency=0.003, fix_noise_position=0.002, fix_noise_yaw=0.001)
    err = _drive(LocalisationPiece(noisy, np.arange(3), np.random.default_rng(5), DT), path)[0][fixes] - \
        path[fixes - 3]
    np.testing.assert_allclose(err.std(axis=0), [0.002, 0.002, 0.001], rtol=0.1)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * np.array([0.002, 0.002, 0.001]) / math.sqrt(len(fixes)))
    first = _drive(LocalisationPiece(spec, np.arange(3), np.random.default_rng(0), DT), path)[0][:3]
    np.testing.assert_array_equal(first[0], path[0])  # before the first fix arrives: the odometry from the start


def test_each_base_drifts_by_its_own_odometry_per_metre():
    """Two bases driven 1 m straight (base 1 along its heading of 90°): base 0 with 3 %/m believes 1.03 m, base 1
    with 0.01 rad/m of yaw drift believes a heading 0.01 rad more and a path bent by d L²/2 (2e-3 relative); each
    equals the same description alone on one base (bit for bit: no draws)."""
    n = 1001
    s = np.linspace(0.0, 1.0, n)
    path = np.zeros((n, 6))
    path[:, 0] = s
    path[:, 3], path[:, 4], path[:, 5] = 2.0, s, 0.5 * math.pi
    specs = (Localisation(drift_per_metre=0.03), Localisation(yaw_drift_per_metre=0.01))
    out = _drive(LocalisationPiece(specs, np.arange(6), np.random.default_rng(0)), path)[0]
    assert out[-1, 0] == pytest.approx(1.03, rel=1e-12) and out[-1, 1] == 0.0 and out[-1, 2] == 0.0
    assert out[-1, 5] == pytest.approx(0.5 * math.pi + 0.01, rel=1e-12)
    assert out[-1, 3] - 2.0 == pytest.approx(-0.01 / 2, rel=2e-3)  # bent towards the believed turn (left of +y)
    for b, spec in enumerate(specs):
        alone = _drive(LocalisationPiece(spec, np.arange(3), np.random.default_rng(0)), path[:, 3 * b : 3 * b + 3])
        np.testing.assert_array_equal(alone[0], out[:, 3 * b : 3 * b + 3])


def test_the_calibration_offset_is_a_constant_frame_offset_in_the_base_frame():
    """With the offset alone the reading is the true pose composed with Δ (p + R(θ) (dx, dy), θ + dyaw, 1e-12) at
    every step of a random path, and the command is turned by −dyaw."""
    path = _path(1, 500, seed=4)
    d = (0.01, -0.02, 0.03)
    out, _, cmd = _drive(LocalisationPiece(Localisation(calibration_offset=d), np.arange(3),
                                           np.random.default_rng(0)), path)
    c, s = np.cos(path[:, 2]), np.sin(path[:, 2])
    want = np.stack([path[:, 0] + c * d[0] - s * d[1], path[:, 1] + s * d[0] + c * d[1], path[:, 2] + d[2]], axis=1)
    np.testing.assert_allclose(out, want, atol=1e-12)
    c, s = math.cos(-d[2]), math.sin(-d[2])
    np.testing.assert_allclose(cmd[:, 0], 3.0 * (c * path[:, 0] - s * path[:, 1]), atol=1e-12)


def test_a_one_centimetre_offset_moves_the_believed_grips_by_one_centimetre_and_the_true_ones_not_at_all(zero):
    """The team at rest (zero gains: ξ_d stays where the grips start) on the paper's bar for 1 s, with a 1 cm
    calibration offset along the base's x: every row's believed grip points (xi) are the true ones (xi_true) plus the
    offset turned into the world by the base's yaw (1e-9), and the true ones are those of the run without the offset
    (1e-9 m: the belief never reaches the physics), the true base too."""
    sc = load_scenario("paper_bar")
    runs = [run_simulation(zero, dataclasses.replace(sc, imperfections=build_imperfections(imp)), gain="relaxed",
                           duration=1.0, stop_when_settled=False).record
            for imp in ({}, {"localisation": {"calibration_offset": [0.01, 0.0, 0.0]}})]
    ideal, offset = runs
    yaw = offset.platform[:, 2]
    shift = 0.01 * np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    np.testing.assert_allclose(offset.xi - offset.xi_true, np.repeat(shift[:, None], 2, axis=1), atol=1e-9)
    assert np.linalg.norm(offset.xi - offset.xi_true, axis=2).min() == pytest.approx(0.01, abs=1e-9)
    np.testing.assert_allclose(offset.xi_true, ideal.xi_true, atol=1e-9)
    np.testing.assert_allclose(offset.platform, ideal.platform, atol=1e-9)
    np.testing.assert_allclose(offset.platform_believed[:, :2] - offset.platform[:, :2], shift[:, :2], atol=1e-12)


def test_with_a_calibration_offset_the_team_reaches_the_goal_in_its_belief_and_misses_it_in_truth(design):
    """The relaxed team to the paper's goal with a 1 cm offset along its base's x: it settles with its believed grips
    where the ideal team's are (1 mm), and its true grips off them by the offset turned by the base's yaw (1 mm)."""
    sc = load_scenario("paper_bar")
    ideal, off = (run_simulation(design, dataclasses.replace(sc, imperfections=build_imperfections(imp)),
                                 gain="relaxed", duration=40.0)
                  for imp in ({}, {"localisation": {"calibration_offset": [0.01, 0.0, 0.0]}}))
    assert ideal.stop_reason == off.stop_reason == "settled"
    a, b = ideal.record, off.record
    np.testing.assert_allclose(b.xi[-1], a.xi[-1], atol=1e-3)
    yaw = b.platform[-1, 2]
    np.testing.assert_allclose(b.xi_true[-1] - a.xi_true[-1],
                               np.repeat([[-0.01 * math.cos(yaw), -0.01 * math.sin(yaw), 0.0]], 2, axis=0), atol=1e-3)


def test_on_separate_bases_one_robots_offset_squeezes_the_object():
    """four_base_box, relaxed, 5 s, base 0 alone offset by 1 cm (one table per base): only arm 0's believed grip is
    off its true one (by 1 cm, 1e-9; the others 0 exactly), and the disagreement between the bases' beliefs raises
    the RMS internal force along the edges (wrist sensors) above twice the ideal run's (measured 0.14 → 0.37 N)."""
    sc = load_scenario("four_base_box")
    design = run_design(sc.design_config("fast")).to_design()
    runs = [run_simulation(design, dataclasses.replace(sc, imperfections=build_imperfections(imp)), gain="relaxed",
                           duration=5.0, stop_when_settled=False)
            for imp in ({}, {"localisation": [{"calibration_offset": [0.01, 0.0, 0.0]}, {}, {}, {}]})]
    ideal, offset = runs
    gap = np.linalg.norm(offset.record.xi - offset.record.xi_true, axis=2)
    np.testing.assert_allclose(gap[:, 0], 0.01, atol=1e-9)
    assert np.all(gap[:, 1:] == 0.0)
    assert offset.summary["rms_axial_force"] > 2.0 * ideal.summary["rms_axial_force"]
    print(f"four_base_box RMS internal force: ideal {ideal.summary['rms_axial_force']:.3f} N, one base offset by "
          f"1 cm {offset.summary['rms_axial_force']:.3f} N")


def test_in_the_loop_each_base_has_its_own_localisation_and_the_fix_its_latency():
    """two_base_bar, relaxed, 2 s recorded every step: base 0 (odometry 5 %/m and 5 %/rad, a 250 Hz fix 3 ms late)
    believes, at every step a fix arrives, exactly the true pose of 3 steps before; base 1 (a 1 cm offset along its
    y, white noise 1 mm) reads its true pose plus the offset turned by its yaw plus noise of σ 1 mm (2000 steps:
    within 10 %); the same seed gives the same bits."""
    sc = load_scenario("two_base_bar")
    design = run_design(sc.design_config("fast")).to_design()
    imp = build_imperfections({"localisation": [
        {"drift_per_metre": 0.05, "drift_per_radian": 0.05, "fix_rate": 250.0, "fix_latency": 0.003},
        {"calibration_offset": [0.0, 0.01, 0.0], "noise_position": 0.001}]})
    runs = [run_simulation(design, dataclasses.replace(sc, imperfections=imp), gain="relaxed", duration=2.0,
                           record_every=1, stop_when_settled=False, seed=3).record for _ in range(2)]
    r = runs[0]
    fixes = np.arange(3, len(r.t), 4)
    np.testing.assert_array_equal(r.platform_believed[fixes, :3], r.platform[fixes - 3, :3])
    assert np.abs(np.diff(r.platform[:, :2], axis=0)).max() > 1e-4  # the base moves: a late fix is a stale one
    yaw = r.platform[:, 5]
    noise = r.platform_believed[:, 3:5] - r.platform[:, 3:5] - 0.01 * np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    np.testing.assert_allclose(noise.std(axis=0), [0.001, 0.001], rtol=0.1)
    np.testing.assert_array_equal(r.platform_believed[:, 5], r.platform[:, 5])  # no yaw error on base 1
    np.testing.assert_array_equal(runs[0].platform_believed, runs[1].platform_believed)
    np.testing.assert_array_equal(runs[0].xi, runs[1].xi)


def test_a_localised_run_is_the_same_in_memory_streamed_and_stage_by_stage(tmp_path):
    """two_base_bar, 1 s, a fix on base 0 and a drawn calibration error on base 1: the streamed record and the
    stage-by-stage step's record equal the in-memory fast path's, bit for bit."""
    sc = load_scenario("two_base_bar")
    design = run_design(sc.design_config("fast")).to_design()
    imp = build_imperfections({"localisation": [
        {"drift_per_metre": 0.05, "fix_rate": 250.0, "fix_latency": 0.003, "noise_yaw": 0.001},
        {"calibration_error_position": 0.01, "noise_position": 0.001}]})
    run = dataclasses.replace(sc, imperfections=imp)
    kw = {"gain": "relaxed", "duration": 1.0, "stop_when_settled": False, "seed": 4}
    a = run_simulation(design, run, **kw).record
    for b in (run_simulation(design, run, stream=tmp_path / "run", **kw).record,
              run_simulation(design, run, fused_step=False, **kw).record):
        for name in ("platform_believed", "platform", "xi", "xi_true", "tau"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize(("extra", "parts"), [
    ({}, ("state", "history", "platform", "advance")),
    ({"sensor": {"noise_force": 0.1}}, ("history", "platform", "advance")),  # a sensor piece: the gather is the stage's
    ({"platform": [{}, {"lag": 0.05}]}, ("state", "history", "advance")),  # a servo piece: the law is the stage's
])
def test_a_localised_run_keeps_the_fast_path_with_the_stage_by_stage_bits(monkeypatch, extra, parts):
    """two_base_bar, 0.5 s, a localisation on both bases with a yaw offset (so that the command's turn is not the
    identity), a fix and noise: the fast path keeps its state part (the belief inside the impedance kernel's sense)
    and its platform part (the turn in its compiled tail), and its record is the stage-by-stage one, bit for bit;
    with a sensor piece or a platform servo beside it only that part goes back to the stage's own call (same bits)."""
    from sim import loop
    from sim.fused_step import FusedStep

    chosen = []
    real = FusedStep.choose.__func__
    monkeypatch.setattr(FusedStep, "choose", classmethod(lambda cls, **kw: chosen.append(real(cls, **kw)) or
                                                         chosen[-1]))
    sc = load_scenario("two_base_bar")
    design = run_design(sc.design_config("fast")).to_design()
    imp = build_imperfections({"localisation": [
        {"calibration_offset": [0.005, 0.0, 0.02], "fix_rate": 250.0, "fix_latency": 0.003, "noise_yaw": 0.001},
        {"drift_per_metre": 0.05, "noise_position": 0.001, "calibration_error_yaw": 0.01}], **extra})
    run = dataclasses.replace(sc, imperfections=imp)
    kw = {"gain": "relaxed", "duration": 0.5, "stop_when_settled": False, "seed": 5}
    fast = loop.run_simulation(design, run, **kw)
    assert chosen[-1].parts == parts
    stages = loop.run_simulation(design, run, fused_step=False, **kw)
    assert len(chosen) == 1  # (stage by stage: no choice made)
    for field in dataclasses.fields(fast.record):
        assert np.array_equal(getattr(fast.record, field.name), getattr(stages.record, field.name),
                              equal_nan=True), field.name
    assert np.abs(fast.record.platform_believed - fast.record.platform).max() > 1e-3  # the belief is not the truth


def test_the_same_seed_gives_the_same_bits_another_seed_other_draws(design):
    noisy = {"localisation": {"noise_position": 0.001, "noise_yaw": 0.001, "random_walk_per_metre": 0.002,
                              "fix_rate": 100.0, "fix_latency": 0.003, "fix_noise_position": 0.001}}
    sc = dataclasses.replace(load_scenario("paper_bar"), imperfections=build_imperfections(noisy))
    a, b, c = (run_simulation(design, sc, gain="relaxed", duration=0.5, seed=s, stop_when_settled=False).record
               for s in (1, 1, 2))
    np.testing.assert_array_equal(a.platform_believed, b.platform_believed)
    np.testing.assert_array_equal(a.xi, b.xi)
    assert not np.array_equal(a.platform_believed, c.platform_believed)


# --- the descriptions: tables, lists, old table, bad input ------------------------------------------------------------
def test_one_table_is_every_bases_a_list_one_per_base_and_the_odometry_table_the_one_base_case():
    one = build_imperfections({"localisation": {"noise_yaw": 1e-3}})
    assert list_base_localisations(one, 3) == (Localisation(noise_yaw=1e-3),) * 3 and one.active == ("localisation",)
    per = build_imperfections({"localisation": [{"noise_yaw": 1e-3}, {"calibration_offset": [0.01, 0, 0]}]})
    assert list_base_localisations(per, 2)[1].calibration_offset == (0.01, 0.0, 0.0)
    over = build_imperfections({"localisation": {"drift_per_metre": 0.02}}, base=per)  # a table over a list: every base
    assert [s.drift_per_metre for s in over.localisation] == [0.02, 0.02] and over.localisation[0].noise_yaw == 1e-3
    old = build_imperfections({"odometry": {"drift_per_metre": 0.02}})
    assert list_base_localisations(old, 1) == (Localisation(drift_per_metre=0.02),) and old.active == ("odometry",)
    assert list_base_localisations(Imperfections(), 2) is None
    assert list_base_localisations(build_imperfections({"localisation": [{}, {}]}), 2) is None
    sc = apply_overrides(load_scenario("paper_bar"), {"imperfections.localisation.fix_rate": 100.0})
    assert sc.imperfections.localisation.fix_rate == 100.0
    toml = build_scenario({"name": "t", "base": "paper_bar", "imperfections": {"localisation": [
        {"fix_rate": 500.0, "fix_latency": 0.002}]}})
    assert toml.imperfections.localisation[0].count_fix_steps(DT) == (2, 2)


def test_the_python_api_takes_descriptions_or_tables_and_refuses_anything_else():
    imp = Imperfections(localisation=[Localisation(noise_yaw=1e-3), {"calibration_offset": [0.0, 0.01, 0.0]}])
    assert imp.localisation == (Localisation(noise_yaw=1e-3), Localisation(calibration_offset=(0.0, 0.01, 0.0)))
    with pytest.raises(ConfigError, match=r"imperfections.localisation: expected a Localisation or a list of them "
                                          r"\(one per base\); received str"):
        Imperfections(localisation="odometry")
    assert Odometry(noise_yaw=1e-3).to_localisation() == Localisation(noise_yaw=1e-3)


@pytest.mark.parametrize(("values", "message"), [
    ({"fix_rate": -1.0}, r"imperfections.localisation.fix_rate \[Hz\] must be a finite number >= 0; received -1"),
    ({"fix_latency": 0.003}, r"imperfections.localisation.fix_latency is 0.003 but there is no fix \(fix_rate 0"),
    ({"fix_noise_yaw": 0.1}, r"fix_noise_yaw is 0.1 but there is no fix"),
    ({"fix_latency": -0.003, "fix_rate": 100.0}, r"imperfections.localisation.fix_latency must be a finite number >= 0"),
    ({"calibration_offset": [0.01, 0.0]}, r"calibration_offset \(dx \[m\], dy \[m\], dyaw \[rad\]\): expected shape "
                                          r"\(3,\) but received \(2,\)"),
    ({"drift_per_metre": -1.0}, r"imperfections.localisation.drift_per_metre must be a finite number > -1"),
    ({"noise_position": -0.1}, r"imperfections.localisation.noise_position must be a finite number >= 0"),
    ({"fix_hz": 1.0}, r"imperfections.localisation: unknown key\(s\) 'fix_hz'; valid keys: calibration_offset"),
])
def test_bad_values_are_clear_errors_naming_the_field(values, message):
    with pytest.raises(ConfigError, match=message):
        build_imperfections({"localisation": values})


def test_a_period_or_latency_off_the_step_grid_is_refused_with_the_nearest_that_are_on_it(design, tmp_path):
    """Refused with the nearest whole numbers of steps; in a run, when it is built: no step, no output folder."""
    with pytest.raises(ConfigError, match=r"fix_rate 350 Hz is a period of 2.857 physics steps of 1 ms; expected a "
                                          r"whole number of steps: e.g. 500 Hz \(2 steps\) or 333.3333333 Hz"):
        Localisation(fix_rate=350.0).count_fix_steps(DT)
    with pytest.raises(ConfigError, match=r"fix_latency 0.0025 s is 2.5 physics steps of 1 ms; expected a whole "
                                          r"number of steps: e.g. 0.002 s or 0.003 s"):
        Localisation(fix_rate=100.0, fix_latency=0.0025).count_fix_steps(DT)
    assert Localisation(fix_rate=1000.0 / 3.0, fix_latency=0.003).count_fix_steps(DT) == (3, 3)  # QualiSys-like
    sc = dataclasses.replace(load_scenario("paper_bar"), imperfections=build_imperfections(
        {"localisation": {"fix_rate": 350.0}}))
    with pytest.raises(ConfigError, match=r"fix_rate 350 Hz"):
        run_simulation(design, sc, gain="relaxed", duration=0.01, stream=tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_list_with_the_wrong_number_of_bases_and_both_tables_at_once_are_refused():
    per = build_imperfections({"localisation": [{"noise_yaw": 1e-3}] * 3})
    with pytest.raises(ConfigError, match=r"imperfections.localisation: 3 tables \(\[\[imperfections.localisation\]\], "
                                          r"one per base\) for a team of 2 bases; expected 2"):
        list_base_localisations(per, 2)
    with pytest.raises(ConfigError, match=r"expected one Localisation per base \(1\)"):
        LocalisationPiece(per.localisation, np.arange(3), np.random.default_rng(0))
    with pytest.raises(ConfigError, match=r"imperfections.odometry and imperfections.localisation are both set"):
        build_imperfections({"odometry": {"noise_yaw": 1e-3}, "localisation": {"noise_yaw": 1e-3}})
    with pytest.raises(ConfigError, match=r"imperfections.localisation: expected one table per base .* received an "
                                          r"empty list"):
        build_imperfections({"localisation": []})
    with pytest.raises(ConfigError, match=r"imperfections.localisation\[1\]: unknown key\(s\) 'bias'"):
        build_imperfections({"localisation": [{}, {"bias": 1.0}]})
    with pytest.raises(ConfigError, match=r"a fix .* needs the physics step dt \[s\]; received dt None"):
        LocalisationPiece(Localisation(fix_rate=100.0), np.arange(3), np.random.default_rng(0))
    with pytest.raises(ConfigError, match=r"idx must hold x, y, yaw of each base \(3B entries\); received 4"):
        LocalisationPiece(Localisation(noise_yaw=1e-3), np.arange(4), np.random.default_rng(0))


def test_the_hooks_refuse_arrays_the_kernel_cannot_read():
    piece = LocalisationPiece(Localisation(noise_yaw=1e-3), np.arange(3), np.random.default_rng(0))
    with pytest.raises(TypeError, match=r"LocalisationPiece.sense_state: q must be a contiguous float64 vector"):
        piece.sense_state(np.zeros(6)[::2], np.zeros(3))
    with pytest.raises(TypeError, match=r"LocalisationPiece.command: applied must be a contiguous float64 vector of 3"):
        piece.command(np.zeros(3), np.zeros(4))
    with pytest.raises(IndexError, match=r"the base dofs' indices \[0, 1, 2\] must lie in q \(2\) and v \(3\)"):
        piece.sense_state(np.zeros(2), np.zeros(3))
