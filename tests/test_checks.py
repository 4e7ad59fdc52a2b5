"""coopsim.checks.read_table, the one TOML table → frozen dataclass reader, and each table that is read with it:
every wrong table is refused with a message that names the table's path, lists the valid keys and what was received."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import pytest

from controller.config import load_config
from controller.registry import ControllerEntry, ControllerSpec, load_controller
from coopsim.checks import check_table, read_table
from coopsim.errors import ConfigError
from coopsim.scenario import load_scenario, read_scenario_file
from coopsim.scenario.imperfections import Push, build_imperfections
from experiments.sweep import build_sweep, read_sweep
from models.arms.urdf_arm import build_urdf_arm_spec
from models.objects import build_object_spec


@dataclass(frozen=True)
class Wheel:
    """A tiny table: ``radius`` is required, ``spokes`` has a default; both checked here, once."""

    radius: float
    spokes: int = 3

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ConfigError(f"wheel.radius must be > 0; received {self.radius!r}")


@dataclass(frozen=True)
class Cart:
    front: Wheel = dataclasses.field(default_factory=lambda: Wheel(0.1))
    wheels: tuple = ()


def _raises(message: str):
    return pytest.raises(ConfigError, match="^" + re.escape(message) + "$")


# --- the reader --------------------------------------------------------------------------------------------------
def test_a_table_becomes_its_dataclass_or_over_a_base():
    assert read_table({"radius": 0.2}, Wheel, "wheel") == Wheel(0.2)
    base = Wheel(0.2, spokes=5)
    assert read_table({"spokes": 7}, Wheel, "wheel", base=base) == Wheel(0.2, spokes=7)
    assert read_table({}, Wheel, "wheel", base=base) is not base and read_table({}, Wheel, "wheel", base=base) == base


def test_a_sequence_of_keys_gives_a_checked_copy():
    table = {"b": 1}
    out = read_table(table, ("a", "b"), "t")
    assert out == {"b": 1} and out is not table
    out["c"] = 2
    assert table == {"b": 1}


def test_unknown_keys_are_listed_sorted_with_the_valid_ones_in_order():
    with _raises("wheel: unknown key(s) 'axle', 'colour'; valid keys: radius, spokes"):
        read_table({"radius": 1.0, "colour": "red", "axle": 1}, Wheel, "wheel")
    with _raises("t: unknown key(s) 'x'; valid keys: b, a"):
        read_table({"x": 1}, ("b", "a"), "t")
    with _raises("t: unknown key(s) 'x'; valid keys: none"):
        read_table({"x": 1}, (), "t")


def test_the_noun_and_the_note_are_part_of_the_message():
    with _raises("controller 'w': unknown parameter(s) 'x'; valid parameters: radius, spokes"):
        read_table({"x": 1}, Wheel, "controller 'w'", noun="parameter")
    with _raises("unknown configuration key(s) 'x'; valid keys: a"):
        read_table({"x": 1}, ("a",), "", noun="configuration key")
    with _raises("object: unknown key(s) 'x' for a bar; valid keys: a"):
        read_table({"x": 1}, ("a",), "object", note="for a bar")


def test_missing_keys_name_every_required_one():
    with _raises("wheel: missing key(s) 'radius'; required keys: radius"):
        read_table({"spokes": 2}, Wheel, "wheel")
    with _raises("t: missing key(s) 'a', 'c'; required keys: a, b, c"):
        read_table({"b": 1}, ("a", "b", "c"), "t", required=("a", "b", "c"))
    with _raises("wheel: missing key(s) 'spokes'; required keys: spokes"):  # nothing else is needed over a base
        read_table({}, Wheel, "wheel", base=Wheel(1.0), required=("spokes",))
    with _raises("w: missing parameter(s) 'radius'; required parameters: radius"):
        read_table({}, Wheel, "w", noun="parameter")


def test_unknown_keys_are_named_before_missing_ones():
    with _raises("wheel: unknown key(s) 'radios'; valid keys: radius, spokes"):
        read_table({"radios": 1.0}, Wheel, "wheel")


@pytest.mark.parametrize("value", [3, "radius = 1", [("radius", 1.0)], None])
def test_a_value_that_is_not_a_table_is_refused(value):
    with _raises(f"wheel: expected a table; received {value!r}"):
        read_table(value, Wheel, "wheel")
    with _raises(f"random: expected a table with samples and seed; received {value!r}"):
        read_table(value, ("samples", "seed"), "random", expected="a table with samples and seed")
    with _raises(f"arms: expected tables [arms.<name>]; received {value!r}"):
        check_table(value, "arms", "tables [arms.<name>]")


def test_nested_tables_get_their_dotted_path():
    seen = {}

    def front(value, where):
        seen["front"] = where
        return read_table(value, Wheel, where)

    def wheels(value, where):
        return tuple(read_table(w, Wheel, f"{where}[{i}]") for i, w in enumerate(value))

    convert = {"front": front, "wheels": wheels}
    cart = read_table({"front": {"radius": 0.3}, "wheels": [{"radius": 0.1}]}, Cart, "cart", convert=convert)
    assert cart == Cart(Wheel(0.3), (Wheel(0.1),)) and seen["front"] == "cart.front"
    with _raises("cart.front: unknown key(s) 'size'; valid keys: radius, spokes"):
        read_table({"front": {"size": 1}}, Cart, "cart", convert=convert)
    with _raises("scenario.cart.wheels[1]: missing key(s) 'radius'; required keys: radius"):
        read_table({"wheels": [{"radius": 0.1}, {}]}, Cart, "scenario.cart", convert=convert)
    with _raises("front: expected a table; received 2"):  # no "<where>." before a top-level key
        read_table({"front": 2}, Cart, "", convert=convert)


def test_one_convert_for_every_value():
    out = read_table({"a": [1, 2], "b": [3]}, ("a", "b"), "t", convert=lambda v, where: (where, tuple(v)))
    assert out == {"a": ("t.a", (1, 2)), "b": ("t.b", (3,))}


def test_the_dataclass_checks_the_values_and_a_type_error_names_the_table():
    with _raises("wheel.radius must be > 0; received -1.0"):  # the dataclass's own message, unchanged
        read_table({"radius": -1.0}, Wheel, "wheel")
    with pytest.raises(ConfigError, match=r"^wheel: '>' not supported"):  # a table where a number belongs
        read_table({"radius": {"r": 1}}, Wheel, "wheel")


# --- every table read with it: one wrong table each, the message names the table's path ----------------------
@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("colour = 1\n", "scenario: unknown key(s) 'colour'; valid keys: name, base, description"),
        ("[team]\ncolour = 1\n", "team: unknown key(s) 'colour'; valid keys: arms, mounts, grips"),
        ("team = 3\n", "team: expected a table; received 3"),
        ("[goal]\nyaw = 1\n", "goal: unknown key(s) 'yaw'; valid keys: points, translation, yaw_deg"),
        ("[design]\nn_robots = 3\n", "design: unknown key(s) 'n_robots' (n_robots, start, goal, edges and ic_shifts "
                                     "come from the scenario's team, goal, edges and ic_shifts); valid keys: preset, "
                                     "imp_M"),
        ("design = 3\n", "design: expected a table; received 3"),
        ("[impedance]\nk_rot = 1\n", "impedance: unknown key(s) 'k_rot'; valid keys: rot_stiffness, rot_damping"),
        ("[run]\nsed = 1\n", "run: unknown key(s) 'sed'; valid keys: duration, seed"),
        ("[object]\nweight = 2.0\n", "object: unknown key(s) 'weight' for a bar; valid keys: kind, mass"),
        ("object = 2.0\n", "object: expected a table; received 2.0"),
        ("controller = 'lqr'\n", "controller: expected a table (name or target, and parameters); received 'lqr'"),
        ("[controller]\nname = 'rigid'\nq = 1\n", "controller: controller 'rigid': unknown parameter(s) 'q'; valid "
                                                  "parameters: q_position"),
        ("[imperfections]\nwind = 1\n", "imperfections: unknown key(s) 'wind'; valid keys: sensor, actuation"),
        ("[imperfections.sensor]\nnoise = 1\n", "imperfections.sensor: unknown key(s) 'noise'; valid keys: "
                                                "noise_force"),
        ("[imperfections]\nsensor = 1\n", "imperfections.sensor: expected a table; received 1"),
        ("[[imperfections.pushes]]\nstart = 1.0\nduration = 0.1\nforce = [1, 0, 0]\n[[imperfections.pushes]]\n"
         "start = 2.0\n", "imperfections.pushes[1]: missing key(s) 'duration', 'force'; required keys: start, "
                          "duration, force"),
        ("[imperfections]\npushes = 1\n", "imperfections.pushes: expected an array of tables"),
        ("[arms.mine]\ncolour = 1\n", "arms.mine: unknown key(s) 'colour'; valid keys: urdf, example_robot_data"),
        ("[arms.mine]\nurdf = 'a.urdf'\n", "arms.mine: missing key(s) 'flange_link', 'tool_length', 'posture_deg'"),
        ("[arms.mine]\nflange_link = 'f'\ntool_length = 0.1\nposture_deg = [0]\n",
         "arms.mine: missing key(s) urdf or example_robot_data (exactly one); received neither"),
        ("arms = 1\n", "arms: expected tables [arms.<name>]; received 1"),
    ],
)
def test_every_scenario_table_names_its_path(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="^" + re.escape(f"scenario file {str(path)!r}: {message}")):
        read_scenario_file(path)


def test_a_scenario_made_in_code_has_its_design_keys_checked():
    with pytest.raises(ConfigError, match=r"^design: unknown key\(s\) 'n_robots' \(n_robots, .*; valid keys: imp_M"):
        dataclasses.replace(load_scenario("paper_bar"), design={"n_robots": 3})


def test_imperfection_tables_name_their_path():
    with _raises("imperfections: expected a table; received 3"):
        build_imperfections(3)
    with pytest.raises(ConfigError, match=r"^imperfections\.safety: unknown key\(s\) 'threshold'; valid keys: "):
        build_imperfections({"safety": {"threshold": 1.0}})
    with _raises("imperfections.pushes[0]: expected a table; received 3"):
        build_imperfections({"pushes": [3]})
    assert build_imperfections({"pushes": [{"start": 1.0, "duration": 0.5, "force": [1, 0, 0]}]}).pushes == (
        Push(1.0, 0.5, (1, 0, 0)),)


def test_a_configuration_file_names_the_file_and_the_key(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("horizon = 3.0\n")
    with pytest.raises(ConfigError, match="^" + re.escape(f"configuration file {str(path)!r}: unknown configuration "
                                                          "key(s) 'horizon'; valid keys: preset, n_robots, ")):
        load_config(path)


def test_controller_parameters_name_the_controller():
    with pytest.raises(ConfigError, match=r"^controller 'lqr_force': unknown parameter\(s\) 'kpp'; valid parameters: "
                                          r"motion_gain, kp"):
        load_controller("lqr_force").parse_params({"kpp": 1.0})
    with _raises("controller 'lqr': expected a table of parameters (name = value); received 3"):
        load_controller("lqr").parse_params(3)
    with pytest.raises(ConfigError, match=r"^scenario\.controller: controller 'rigid': unknown parameter\(s\) 'q'; "):
        ControllerSpec.from_table({"name": "rigid", "q": 1.0}, where="scenario.controller")
    entry = ControllerEntry("wheel", Wheel, lambda params, gains: params)
    with _raises("controller 'wheel': missing parameter(s) 'radius'; required parameters: radius"):
        entry.parse_params({})
    assert entry.parse_params({"radius": 0.5, "spokes": 4}) == Wheel(0.5, 4)


def test_an_object_table_names_its_kind():
    with _raises("object: unknown key(s) 'radius' for a box; valid keys: kind, mass, grasp_points, height, length, "
                 "width"):
        build_object_spec({"kind": "box", "radius": 0.1}, None)
    with _raises("object: expected a table; received 'bar'"):
        build_object_spec("bar", None)


def test_an_arm_table_names_the_arm():
    with pytest.raises(ConfigError, match=r"^arms\.ur9: unknown key\(s\) 'colour'; valid keys: urdf, "):
        build_urdf_arm_spec("ur9", {"colour": "red"})
    both = {"urdf": "a.urdf", "example_robot_data": "ur5", "flange_link": "f", "tool_length": 0.1,
            "posture_deg": [0.0]}
    with _raises("arms.ur9: missing key(s) urdf or example_robot_data (exactly one); received both"):
        build_urdf_arm_spec("ur9", both)


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"colour": 1}, "unknown key(s) 'colour'; valid keys: name, scenario, preset, gains, controllers, ics, seeds, "
                        "duration, record_rrd, overrides, axes, random, description"),
        ({"axes": [{"path": "object.mass", "values": [1.0]}, {"path": "object.mass", "colour": 1}]},
         "axes[1]: unknown key(s) 'colour'; valid keys: path, values, distribution, low, high, mean, std"),
        ({"axes": [3]}, "axes[0]: expected a table with path and values, or path and distribution; received 3"),
        ({"axes": [{"path": "object.mass", "values": [1.0], "low": 1.0}]},
         "axes[0] (object.mass): unknown key(s) 'low' for grid values (low, high, mean and std belong to a "
         "distribution); valid keys: path, values"),
        ({"random": {"samples": 1, "colour": 1}}, "random: unknown key(s) 'colour'; valid keys: samples, seed"),
        ({"random": 3}, "random: expected a table with samples and seed; received 3"),
    ],
)
def test_every_sweep_table_names_its_path(raw, message):
    with _raises(message):
        build_sweep(raw)


def test_a_sweep_file_names_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('scenario = "paper_free"\n[[axes]]\npath = "design.q_bar"\nvalue = [1.0]\n')
    with pytest.raises(ConfigError, match="^" + re.escape(f"sweep file {str(path)!r}: axes[0]: unknown key(s) "
                                                          "'value'; valid keys: path, values")):
        read_sweep(path)
