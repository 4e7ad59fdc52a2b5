"""``coopsim scenarios``: the built-in scenarios, one line each, and where the scenario and sweep files that ship
with coopsim are (``--show NAME|FILE`` prints one in full).

    coopsim scenarios
    coopsim scenarios --show three_arm_plate
    coopsim scenarios --show heavy_bar          # a shipped scenario file, by name
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from coopsim.errors import ConfigError
from coopsim.resources import describe_builtins
from coopsim.scenario import ALIASES, SCENARIOS, list_scenario_fields, load_scenario
from experiments.arguments import describe


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="coopsim scenarios", description=describe(__doc__))
    p.add_argument("--show", metavar="NAME|FILE", help="print one scenario's fields, its design problem and scene")
    p.add_argument("--fields", action="store_true", help="list the dotted field paths a scenario file may set")
    args = p.parse_args(argv)
    if args.fields:
        print("\n".join(list_scenario_fields()))
        return 0
    if args.show is None:
        for name in SCENARIOS:
            print(load_scenario(name).describe())
        print(f"(aliases: {', '.join(f'{a} = {b}' for a, b in ALIASES.items())}; a scenario file: see "
              "`coopsim scenarios --fields`)")
        print(f"scenario files shipped with coopsim, by name (--scenario NAME) or path: {describe_builtins('scenario')}")
        print(f"sweep files shipped with coopsim: {describe_builtins('sweep')}")
        return 0
    try:
        s = load_scenario(args.show)
    except ConfigError as exc:
        print(f"coopsim scenarios: {exc}", file=sys.stderr)
        return 2
    cfg = s.design_config()
    print(s.describe())

    mounts = [[round(m[0], 4), round(m[1], 4), round(float(np.degrees(m[2])), 2)] for m in s.team.mounts]
    print(f"  arms: {list(s.team.arms)}; mounts (x, y [m], yaw [deg]): {mounts}")
    home = s.team.platform_home
    print(f"  home grip points [m]: {np.round(s.team.grips, 4).tolist()}; platform home (x, y [m], yaw [deg]): "
          f"{[round(home[0], 4), round(home[1], 4), round(float(np.degrees(home[2])), 2)]}")
    if s.team.n_bases > 1:
        homes = [[round(x, 4), round(y, 4), round(float(np.degrees(a)), 2)] for x, y, a in s.team.base_poses]
        print(f"  bases (per arm): {list(s.team.arm_bases)}; base homes (x, y [m], yaw [deg]): {homes}; "
              f"footprint half side {s.team.base_footprint} m")
    if s.imperfections.active:
        print(f"  imperfections: {', '.join(s.imperfections.active)}: {s.imperfections}")
    print(f"  object: {s.team.obj}; rigid edges: {list(s.rigid_edges)}")
    print(f"  goal grip points [m]: {s.goal.compute_points(np.asarray(s.team.grips)).round(4).tolist()}")
    print(f"  design: preset {s.preset}, overrides {dict(s.design)}; N = {cfg.n_robots}, T = {cfg.T} s, "
          f"q_bar = {cfg.q_bar}, margin = {cfg.margin} 1/s")
    print(f"  impedance: {s.impedance}; run: {s.run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
