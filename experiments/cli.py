"""The ``coopsim`` command: one sub-command per experiment script.

Each sub-command is a module of :mod:`experiments` with a ``main(argv=None) -> int``; this dispatcher only picks the
module, so ``coopsim design --help`` shows that script's own options. Exit status: the command's; 2 without a command
or with an unknown one (the usage goes to stderr); 130 when a command is interrupted (Ctrl-C) without handling it,
143 for SIGTERM (which the console command turns into the same interrupt: a run keeps its record).
"""

from __future__ import annotations

import importlib
import sys

from coopsim.errors import describe_interrupt, interrupt_exit_status, raise_on_sigterm

#: sub-command -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "scenarios": ("experiments.scenarios", "list the built-in scenarios (teams, objects, goals)"),
    "design": ("experiments.design", "design the relaxed gain and the LQR baseline -> design.npz/json"),
    "simulate": ("experiments.simulate", "run one gain in one scenario's MuJoCo scene -> run.npz, run.rrd, summary.json"),
    "hypotheses": ("experiments.hypotheses", "the paper's two open hypotheses under imperfections -> tables, figures"),
    "paper": ("experiments.paper", "the paper's Section IV experiment: designs, 20 runs, figures, summary"),
    "sweep": ("experiments.sweep", "parameter grids and Monte Carlo over scenarios -> results.parquet, summary.md"),
    "bench": ("experiments.bench", "every scenario × every controller, ideal and Monte Carlo -> leaderboard.md"),
    "render": ("experiments.render", "a recorded run as an MP4 video (MuJoCo offscreen), the internal force drawn in"),
    "view": ("experiments.view", "one gain's run shown at real time in MuJoCo's viewer, the internal force drawn in"),
}


def _usage() -> str:
    lines = ["usage: coopsim <command> [options]", "", "commands:"]
    lines += [f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "coopsim <command> --help shows a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``coopsim <command> ...`` to ``experiments.<command>.main``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        print(_usage(), file=sys.stderr)
        return 2
    if args[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(f"coopsim: unknown command {name!r}; expected one of {', '.join(COMMANDS)}\n", file=sys.stderr)
        print(_usage(), file=sys.stderr)
        return 2
    if argv is None:  # the console command: SIGTERM stops it as Ctrl-C does, keeping what was recorded
        raise_on_sigterm()
    try:
        module = importlib.import_module(COMMANDS[name][0])  # (a SIGTERM while it imports is an interrupt too)
        return int(module.main(rest) or 0)
    except KeyboardInterrupt as exc:  # a command that handles Ctrl-C itself returns 130 (143) with its own message
        print(f"\ncoopsim {name}: {describe_interrupt(exc)}", file=sys.stderr)
        return interrupt_exit_status(exc)


if __name__ == "__main__":
    sys.exit(main())
