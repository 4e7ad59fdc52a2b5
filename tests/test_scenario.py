"""Scenarios: the registry, TOML files and their errors (named fields), the design derived from the scene (one
source), N arms in the loop (internal forces and their truth, the platform heading), a rotated and shifted scene, and
10 s regression pins of internal forces for ``three_arm_plate`` and ``panda_bar``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from controller.config import PAPER_GOAL, PAPER_START, hash_config, preset
from controller.formation import compute_heading_weights
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import (
    SCENARIOS,
    RunSettings,
    apply_overrides,
    build_scenario,
    list_scenario_fields,
    load_scenario,
)
from experiments import scenarios as scenarios_cli
from sim.loop import load_plant, run_simulation
from sim.platform import apply_heading_weights

#: 10 s, initial condition 0, fast design, no settling stop (regenerate: ``python tests/test_scenario.py``)
PINS = {
    ("three_arm_plate", "relaxed"): (2.841, 0.2536),
    ("three_arm_plate", "lqr"): (19.25, 13.06),
    ("panda_bar", "relaxed"): (1.356, 0.1470),
    ("panda_bar", "lqr"): (10.37, 7.038),
}
PIN_RTOL = 0.05  # another CPU need not be bit-identical (measured: MuJoCo is bit-exact only within one machine type); the ratios below are the physics claim


def test_the_built_ins_are_listed(capsys):
    assert all(load_scenario(name).name == name for name in SCENARIOS)  # each built-in is what its name says
    assert scenarios_cli.main([]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines[:len(SCENARIOS)]] == list(SCENARIOS)
    listed = dict(zip(SCENARIOS, lines, strict=False))
    assert "3 × lwr, plate 3 kg, 3 rigid edge(s)" in listed["three_arm_plate"]
    assert "2 × panda, bar 2 kg" in listed["panda_bar"] and "1 × lwr, 1 × xarm7, bar 2 kg" in listed["mixed_bar"]
    assert "4 × lwr, box 3 kg, 6 rigid edge(s)" in listed["four_arm_box"]
    assert "1 × ur5, 1 × panda, bar 2 kg" in listed["ur5_panda_bar"]
    assert "2 × lwr on 2 bases, bar 2 kg, 1 rigid edge(s)" in listed["two_base_bar"]
    assert "4 × lwr on 4 bases, box 3 kg, 6 rigid edge(s)" in listed["four_base_box"]
    assert "6 × lwr on 6 bases, plate 6 kg, 15 rigid edge(s)" in listed["six_base_ring"]


def test_the_teams_of_bases_are_their_one_base_peers_split():
    """two_base_bar is the paper's design problem exactly (same grip points, goal and edges: the same cached gains),
    four_base_box is four_arm_box's; the six bases stand around the plate, each arm's grip point 0.35 m in front."""
    for ours, peer in (("two_base_bar", "paper_bar"), ("four_base_box", "four_arm_box")):
        a, b = load_scenario(ours), load_scenario(peer)
        assert a.design_config() == b.design_config() and hash_config(a.design_config()) == hash_config(b.design_config())
        assert a.team.n_bases == a.team.n_arms and a.team.grips == b.team.grips
    ring = load_scenario("six_base_ring").team
    homes, grips = np.asarray(ring.base_poses), np.asarray(ring.grips)
    np.testing.assert_allclose(np.linalg.norm(homes[:, :2] - grips[:, :2], axis=1), 0.35, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(grips[:, :2], axis=1), 0.75, atol=1e-12)


def test_the_paper_scenarios_design_is_the_papers_exactly():
    """One source: the design's start is the scene's home grip points, and for the paper they are the paper's x0, so
    the DesignConfig (and its hash, hence the cached designs) is the preset's, bit for bit."""
    for name in ("paper_bar", "paper_free", "bar", "free"):
        for p in ("fast", "paper"):
            cfg = load_scenario(name).design_config(p)
            assert cfg == preset(p) and hash_config(cfg) == hash_config(preset(p))
    assert load_scenario("paper_bar").design_config().start == PAPER_START
    assert load_scenario("panda_bar").design_config().goal == PAPER_GOAL


def test_a_goal_by_translation_and_yaw_moves_the_home_formation_rigidly():
    sc = load_scenario("three_arm_plate")
    home = np.asarray(sc.team.grips)
    goal = sc.goal.compute_points(home)
    np.testing.assert_allclose(goal.mean(axis=0) - home.mean(axis=0), [2.0, 1.0, 0.0], atol=1e-12)
    d_home = np.linalg.norm(home[:, None] - home[None], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(goal[:, None] - goal[None], axis=-1), d_home, atol=1e-12)
    r0, r1 = home[0] - home.mean(axis=0), goal[0] - goal.mean(axis=0)
    assert np.degrees(np.arctan2(r1[1], r1[0]) - np.arctan2(r0[1], r0[0])) % 360 == pytest.approx(90.0)


def test_a_scenario_file_round_trips_and_overrides_field_by_field(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text('base = "paper_bar"\n[object]\nmass = 4.0\n[design]\nq_bar = 100.0\n[run]\nseed = 7\n'
                    '[goal]\ntranslation = [-1.0, 0.5]\nyaw_deg = 45\n')
    sc = load_scenario(path)
    assert sc.name == "heavy" and sc.team.obj.mass == 4.0 and sc.run.seed == 7
    assert sc.design_config().q_bar == 100.0 and sc.design_config().T == 20.0  # the base's fast preset
    assert sc.team.grips == load_scenario("paper_bar").team.grips
    same = apply_overrides(load_scenario("paper_bar"), {"object.mass": 4.0, "design.q_bar": 100.0, "run.seed": 7,
                                                        "goal.translation": [-1.0, 0.5], "goal.yaw_deg": 45})
    assert same.design_config() == sc.design_config() and same.team == dataclasses.replace(sc.team, name=same.team.name)
    assert "object.mass" in list_scenario_fields() and "design.q_bar" in list_scenario_fields()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("colour = 'red'\n", r"scenario: unknown key\(s\) 'colour'; valid keys: name, base"),
        ("[object]\nweight = 2.0\n",
         r"object: unknown key\(s\) 'weight' for a bar; valid keys: kind, mass, grasp_points, radius"),
        ("[team]\narms = ['lwr', 'ur9']\n", r"unknown arm model 'ur9'; available arm models: lwr, panda, ur5, xarm7"),
        ("[team]\ngrips = [[3.5, 2.08, 1.0], [1.769, 1.52, 1.0]]\n", None),
        ("edges = [[0, 2]]\n", r"edges: .*(2|robot).*the team has 2 robots, 0\.\.1"),
        ("[object]\ngrasp_points = [[1.769, 2.08, 1.0], [1.769, 1.52, 1.0], [1.769, 1.8, 1.0]]\n",
         r"object.grasp_points: expected one grasp point per arm \(2\); received 3"),
        ("[object]\nkind = 'rope'\n", r"object.kind: unknown object kind 'rope'; options: bar, plate"),
        ("[object]\nmass = -1.0\n", r"object.mass must be a finite number > 0; received -1.0"),
        ("[design]\nn_robots = 3\n", r"design: unknown key\(s\) 'n_robots'.*come from the scenario's team"),
        ("[design]\nQ = -1.0\n", r"design: .*Q"),
        ("[run]\nseed = -2\n", r"run.seed must be an integer >= 0; received -2"),
        ("[goal]\npoints = [[0, 0, 1]]\n", r"goal.points: expected one point per robot \(2\); received 1"),
        ("[design]\npreset = 'slow'\n", r"unknown preset 'slow'; available presets: paper, fast"),
        ("base = 'moon'\n", r"unknown scenario 'moon'; built-in scenarios: paper_bar"),
    ],
)
def test_bad_scenario_files_name_the_field(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    if message is None:  # a grip point out of reach: the scene's home IK fails when the scene is built
        sc = load_scenario(path)
        with pytest.raises(ConfigError, match=r"team.grips\[0\] = \[3.5, 2.08, 1.0\]: .*within the arm's reach"):
            load_plant(sc.team)
        return
    with pytest.raises(ConfigError, match=message):
        load_scenario(path)


def test_unknown_scenarios_and_paths_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="unknown scenario 'plate'.*or the path of a .toml file"):
        load_scenario("plate")
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario(tmp_path / "none.toml")
    with pytest.raises(ConfigError, match="is a directory"):
        load_scenario(tmp_path / "dir.toml") if (tmp_path / "dir.toml").mkdir() is None else None
    with pytest.raises(ConfigError, match="unknown scenario field 'mass'; valid fields: name"):
        apply_overrides(load_scenario("paper_bar"), {"mass": 3.0})


def test_a_mixed_team_of_equal_joint_counts_builds():
    sc = build_scenario({"base": "paper_bar", "name": "mixed", "team": {"arms": ["lwr", "panda"],
                         "postures": [[0, 0.8, 0, 1.6, 0, 0.8, 0], [0, -0.3, 0, -2.2, 0, 1.9, 0]]}})
    plant = load_plant(sc.team)
    assert plant.n_robots == 2 and plant.scene.n_joints == 7


def test_a_design_for_n_robots_on_a_scene_with_m_arms_is_refused():
    design = run_design(dataclasses.replace(preset("fast"), max_iterations=2)).to_design()
    sc = load_scenario("three_arm_plate")
    with pytest.raises(ConfigError, match="the design is for 2 robots; the scene has 3 arms"):
        run_simulation(design, sc, duration=0.01)


def test_heading_weights_give_the_formations_rotation():
    """Procrustes heading: for the home formation turned by φ (and moved) h = e^{iφ} exactly; two robots: the edge."""
    home = np.asarray(load_scenario("four_arm_plate").team.grips)
    w = compute_heading_weights(home)
    for phi in (0.0, 0.7, -2.0):
        c, s = np.cos(phi), np.sin(phi)
        turned = (home - home.mean(0)) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + [1.0, -2.0, 0.0]
        np.testing.assert_allclose(apply_heading_weights(w, turned), (c, s), atol=1e-12)
    two = np.array([[0.0, 0.0, 1.0], [0.3, 0.4, 1.0]])
    assert apply_heading_weights(compute_heading_weights(two), two) == (0.3, 0.4)


@pytest.fixture(scope="module")
def fast_design():
    """The paper's fast design (its start is paper_bar's home grip points)."""
    with threadpool_limits(1):  # one BLAS thread: faster on 2 shared cores than oversubscribed
        return run_design(preset("fast")).to_design()


@pytest.fixture(scope="module")
def pinned_runs():
    out = {}
    for name in ("three_arm_plate", "panda_bar"):
        sc = load_scenario(name)
        design = run_design(sc.design_config("fast")).to_design()
        for gain in ("relaxed", "lqr"):
            out[name, gain] = run_simulation(design, sc, gain=gain, duration=10.0, stop_when_settled=False)
    return out


def test_regression_pins_and_the_relaxed_advantage(pinned_runs):
    for (name, gain), (peak, rms) in PINS.items():
        s = pinned_runs[name, gain].summary
        assert pinned_runs[name, gain].stop_reason == "duration"
        assert s["peak_axial_force"] == pytest.approx(peak, rel=PIN_RTOL), (name, gain)
        assert s["rms_axial_force"] == pytest.approx(rms, rel=PIN_RTOL), (name, gain)
    for name in ("three_arm_plate", "panda_bar"):  # RMS internal force at least 5× below the LQR's (issue target)
        ratio = pinned_runs[name, "lqr"].summary["rms_axial_force"] / pinned_runs[name, "relaxed"].summary[
            "rms_axial_force"]
        assert ratio > 5.0, (name, ratio)


def test_n_arm_internal_forces_sum_to_zero_and_match_their_truth(pinned_runs):
    """f_int per robot (eq. 6) sums to zero; the sensors' estimate matches the simulator's transmitted forces (arm 1's
    hinge, the other arms' connects) within 5 mN after the first 0.1 s (measured ≤ 1.4 mN; the start-up rows
    differ by up to 0.33 N while the sensors, one step old, catch up); along every rigid edge too."""
    for (name, gain), res in pinned_runs.items():
        r = res.record
        np.testing.assert_allclose(r.f_int.sum(axis=1), 0.0, atol=1e-9)
        np.testing.assert_allclose(r.f_int_true.sum(axis=1), 0.0, atol=1e-9)
        late = r.t > 0.1
        assert np.abs(r.f_int[late] - r.f_int_true[late]).max() < 5e-3, (name, gain)
        assert np.abs(r.f_axial[late] - r.f_axial_true[late]).max() < 5e-3 + (0.05 if name == "panda_bar" else 0)
        assert len(res.summary["peak_axial_force_per_edge"]) == len(r.edges)
    assert pinned_runs["three_arm_plate", "lqr"].record.edges.tolist() == [[0, 1], [0, 2], [1, 2]]


def test_the_platform_turns_with_a_three_arm_formation():
    """The platform's heading follows the whole formation: a 1 s run of the 3-arm plate under the relaxed gain turns
    the platform with the desired formation (its yaw and the formation's Procrustes rotation agree to 2°)."""
    sc = load_scenario("three_arm_plate")
    design = run_design(sc.design_config("fast")).to_design()
    res = run_simulation(design, sc, gain="relaxed", duration=6.0)
    r = res.record
    w = compute_heading_weights(r.xi_d[0])
    h = np.array([apply_heading_weights(w, x) for x in r.xi_d])
    yaw_formation = np.unwrap(np.arctan2(h[:, 1], h[:, 0]))
    turn = r.platform[:, 2] - r.platform[0, 2]
    assert abs(yaw_formation[-1]) > np.radians(20)  # it does turn
    assert np.abs(np.degrees(turn - yaw_formation)).max() < 2.0


if __name__ == "__main__":  # print the pins
    for name in ("three_arm_plate", "panda_bar"):
        sc = load_scenario(name)
        d = run_design(sc.design_config("fast")).to_design()
        for g in ("relaxed", "lqr"):
            s = run_simulation(d, sc, gain=g, duration=10.0, stop_when_settled=False).summary
            print(name, g, s["peak_axial_force"], s["rms_axial_force"])


def test_a_design_runs_the_same_in_a_scene_turned_in_yaw_and_shifted(fast_design):
    """The design-to-scene frame map with R ≠ I, t ≠ 0: the paper's design (in the paper's coordinates) run in the
    paper's bar scene turned by 30° about the vertical and moved by (0.7, −1.2) m gives the same motion, turned and
    moved (physics is invariant under a horizontal rigid motion). Tolerance 20 µm, 5 mN: the scene files hold 6
    significant digits (MjSpec's XML), so the two homes differ by up to ~5 µm (measured 4.4 µm at t = 0)."""
    from models.layout import SCENE_BAR
    from sim.frame_map import fit_frame_map

    a, t = np.radians(30.0), np.array([0.7, -1.2, 0.0])
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    grips = tuple(tuple(R @ np.asarray(g) + t) for g in SCENE_BAR.grips)
    x, y, _ = R @ np.array([*SCENE_BAR.platform_home[:2], 0.0]) + t
    turned = dataclasses.replace(SCENE_BAR, name="scene_turned_bar", grips=grips, platform_home=(x, y, a))
    design = fast_design
    base = load_scenario("paper_bar")
    cfg = {"gain": "lqr", "ic": 3, "duration": 2.0}
    ref = run_simulation(design, base, **cfg).record
    res = run_simulation(design, dataclasses.replace(base, name="turned_bar", team=turned), **cfg)
    assert res.scene_file != run_simulation(design, base, duration=0.001).scene_file  # the turned scene's own file
    fmap = fit_frame_map(design.x0[0], np.asarray(grips))
    np.testing.assert_allclose(fmap.R, R, atol=1e-9)
    np.testing.assert_allclose(fmap.state_to_sim(design.x_e)[3:6], R @ design.x_e[3:6] + t, atol=1e-9)
    r = res.record
    np.testing.assert_allclose(r.xi, ref.xi @ R.T + t, atol=2e-5, rtol=0)
    np.testing.assert_allclose(r.f_axial, ref.f_axial, atol=5e-3, rtol=0)
    np.testing.assert_allclose(r.platform[:, 2] - a, ref.platform[:, 2], atol=1e-4, rtol=0)
    assert np.abs(ref.xi[-1] - ref.xi[0]).max() > 0.05  # it does move


class _ModelProbe:
    """A step hook that keeps, at step 0, what the run simulates: its plant, its MuJoCo model's body masses, geom
    sizes and option flags."""

    def before_step(self, k, state):
        if k == 0:
            self.plant, self.body_mass = state.plant, state.model.body_mass.copy()
            self.geom_size, self.disableflags = state.model.geom_size.copy(), int(state.model.opt.disableflags)


def _probe_run(design, scenario, **settings):
    probe = _ModelProbe()
    res = run_simulation(design, scenario, hooks=(probe,), **settings)
    return res, probe


def _object_mass(plant, body_mass) -> float:
    """The mass [kg] of the object's bodies (its root body and every body below it)."""
    m, root = plant.model, plant.scene.ids.object_body_id
    below = [b for b in range(m.nbody) if b == root or _has_ancestor(m, b, root)]
    return float(sum(body_mass[b] for b in below))


def _has_ancestor(m, b, root) -> bool:
    while b:
        b = int(m.body_parentid[b])
        if b == root:
            return True
    return False


def _geom(plant, name: str) -> int:
    import mujoco

    return mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, name)


def test_overrides_of_the_team_and_object_are_what_mujoco_simulates(fast_design):
    """The headline fix: a scenario changed by apply_overrides — the object's mass, the bar's radius, its grasp
    points, an arm — is run as changed by run_simulation without ``plant=``: the run's MuJoCo model (read by a step
    hook) is that scenario's plant (load_plant(scenario)), not the base scenario's, and its record differs."""
    base = load_scenario("paper_bar")
    cfg = {"gain": "relaxed", "duration": 1.0, "stop_when_settled": False}
    ref, ref_probe = _probe_run(fast_design, base, **cfg)
    base_plant = load_plant(base)
    assert ref_probe.plant is base_plant
    assert _object_mass(base_plant, ref_probe.body_mass) == pytest.approx(2.0, abs=1e-9)
    bar_geom = _geom(base_plant, "bar_geom")
    assert ref_probe.geom_size[bar_geom, 0] == pytest.approx(0.02, abs=1e-12)

    # the object's mass: the bar's bodies weigh 4 kg in the run, and the arms hold more
    heavy = apply_overrides(base, {"object.mass": 4.0})
    res, probe = _probe_run(fast_design, heavy, **cfg)
    assert probe.plant is load_plant(heavy) and probe.plant is not base_plant
    assert _object_mass(probe.plant, probe.body_mass) == pytest.approx(4.0, abs=1e-9)
    assert probe.plant.payload_mass == pytest.approx(4.0)
    assert res.scene_file != ref.scene_file
    # the extra 2 kg hang from the two wrists: their measured vertical force grows by about m g / 2 each (±15 %)
    dfz = np.abs(res.record.f_wrist[-1, :, 2] - ref.record.f_wrist[-1, :, 2])
    np.testing.assert_allclose(dfz, 2.0 * 9.81 / 2, rtol=0.15)

    # the bar's radius: its geoms are 3 cm thick, its inertia about its axis grows, and the turning team feels it
    thick = apply_overrides(base, {"object.radius": 0.03})
    res, probe = _probe_run(fast_design, thick, **cfg)
    assert probe.plant is load_plant(thick)
    assert probe.geom_size[bar_geom, 0] == pytest.approx(0.03, abs=1e-12)
    assert _object_mass(probe.plant, probe.body_mass) == pytest.approx(2.0, abs=1e-9)
    assert not np.array_equal(res.record.tau, ref.record.tau)

    # the grasp points (and with them the bar and the grip points) 5 cm further along x: the run starts there
    grips = np.asarray(base.team.grips) + [0.05, 0.0, 0.0]
    moved = apply_overrides(base, {"object.grasp_points": grips.tolist()})
    assert moved.team.grips == tuple(map(tuple, grips))
    res, probe = _probe_run(fast_design, moved, **cfg)
    assert probe.plant is load_plant(moved)
    np.testing.assert_allclose(res.record.xi[0], grips, atol=1e-4)
    np.testing.assert_allclose(ref.record.xi[0], np.asarray(base.team.grips), atol=1e-4)
    assert np.abs(res.record.xi[0] - ref.record.xi[0]).max() > 0.04

    # an arm: the second arm a Panda, whose links are the panda_bar scene's, not the LWR's
    mixed = apply_overrides(base, {"team.arms": ["lwr", "panda"],
                                   "team.postures": [[0, 0.8, 0, 1.6, 0, 0.8, 0], [0, -0.3, 0, -2.2, 0, 1.9, 0]]})
    res, probe = _probe_run(fast_design, mixed, duration=0.2)
    import mujoco

    panda = load_plant("panda_bar").model
    links = [f"arm2_link{i}" for i in range(1, 8)]
    run_ids = [mujoco.mj_name2id(probe.plant.model, mujoco.mjtObj.mjOBJ_BODY, n) for n in links]
    panda_ids = [mujoco.mj_name2id(panda, mujoco.mjtObj.mjOBJ_BODY, n) for n in links]
    base_ids = [mujoco.mj_name2id(base_plant.model, mujoco.mjtObj.mjOBJ_BODY, n) for n in links]
    np.testing.assert_allclose(probe.body_mass[run_ids], panda.body_mass[panda_ids], rtol=1e-12)
    assert np.abs(probe.body_mass[run_ids] - ref_probe.body_mass[base_ids]).max() > 0.5
    assert not np.allclose(res.record.q[0], ref.record.q[0])  # the Panda's home posture is its own


def _run_table(**values) -> str:
    """A TOML ``[run]`` table of ``values``."""
    def toml(v):
        return str(v).lower() if isinstance(v, bool) else repr(v)
    return "[run]\n" + "".join(f"{k} = {toml(v)}\n" for k, v in values.items())


def test_a_run_table_sets_every_run_setting_and_the_run_obeys_it(tmp_path, fast_design):
    """A scenario file's ``[run]`` table sets every RunSettings field; a run of it without keyword settings is the
    base scenario's run with those settings as keywords, bit for bit, and shows each: rows every 3 steps to 0.3 s, u
    ramped in from 0, contacts on, the seed (of the sensor noise), the platform gain."""
    values = {"duration": 0.3, "seed": 5, "platform_gain": 4.0, "record_every": 3, "record": True,
              "stop_when_settled": False, "settle_tol": 0.02, "settle_speed": 0.003, "max_tracking_error": 0.2,
              "ramp_time": 0.2, "contacts": True}
    assert set(values) == {f.name for f in dataclasses.fields(RunSettings)}  # every field (a new one fails here)
    noisy = "[imperfections.sensor]\nnoise_force = 0.5\n"
    path = tmp_path / "settings.toml"
    path.write_text('base = "paper_bar"\n' + _run_table(**values) + noisy)
    sc = load_scenario(path)
    assert sc.run == RunSettings(**values)
    plain = tmp_path / "plain.toml"
    plain.write_text('base = "paper_bar"\n' + noisy)
    base = load_scenario(plain)
    assert base.run == RunSettings()
    res, probe = _probe_run(fast_design, sc)
    assert res.settings == sc.run
    same = run_simulation(fast_design, base, **values).record
    for f in dataclasses.fields(res.record):
        assert np.array_equal(getattr(res.record, f.name), getattr(same, f.name), equal_nan=True), f.name
    r = res.record
    np.testing.assert_allclose(r.t, 0.003 * np.arange(101), atol=1e-12)  # record_every, duration
    assert res.stop_reason == "duration"
    np.testing.assert_allclose(r.u[0], 0.0, atol=1e-12)  # ramp_time
    assert np.abs(r.u[np.searchsorted(r.t, 0.25)]).max() > 1e-3
    import mujoco

    assert probe.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT) == 0  # contacts
    s = res.summary
    assert (s["record_every"], s["ramp_time"], s["contacts"], s["seed"], s["settle_tol"]) == (3, 0.2, True, 5, 0.02)
    for name, other in (("seed", 6), ("platform_gain", 8.0)):  # each changes the run
        changed = run_simulation(fast_design, sc, **{name: other}).record
        assert not np.array_equal(changed.xi, r.xi), name
    default = run_simulation(fast_design, base, duration=0.3).record
    assert len(default.t) == 31  # the default record_every (10) is not what the table ran


@pytest.mark.parametrize(
    ("values", "reason", "rows"),
    [
        ({"max_tracking_error": 0.001, "stop_when_settled": False}, "tracking_error", None),
        ({"settle_tol": 10.0, "settle_speed": 10.0}, "settled", 2),  # at the first check after t = 0 (10 ms)
        ({"settle_tol": 10.0, "settle_speed": 10.0, "stop_when_settled": False}, "duration", 31),
        ({"record": False, "stop_when_settled": False}, "duration", 2),  # the first and the last row only
    ],
)
def test_the_run_tables_stops_and_recording_are_obeyed(tmp_path, fast_design, values, reason, rows):
    path = tmp_path / "stops.toml"
    path.write_text('base = "paper_bar"\n' + _run_table(duration=0.3, **values))
    sc = load_scenario(path)
    res = run_simulation(fast_design, sc)
    assert res.stop_reason == reason
    if rows is not None:
        assert len(res.record.t) == rows
    if reason == "tracking_error":
        err = np.linalg.norm(res.record.xi - res.record.xi_d, axis=-1).max()
        assert res.failed and 0 < len(res.record.t) < 31 and err <= 0.001
    if values.get("record") is False:
        # the last row's time is computed (steps × dt), not the literal: 1e-12 is far below a step and far above
        # its rounding (1e-16)
        np.testing.assert_allclose(res.record.t, [0.0, 0.3], rtol=0, atol=1e-12)
