"""``sb3-core-zoo`` / ``python -m zoo_plugin``: RL-Zoo's command line with sb3_core's algorithms registered.

Mirrors ``rl_zoo3.cli``: ``<command> [zoo arguments]`` with the commands ``train``, ``enjoy``, ``plot_train``,
``plot_from_file`` and ``all_plots``; the arguments are the zoo's own (``--help`` lists them).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence

from zoo_plugin.registration import register
from zoo_plugin.validation import HyperparameterError

PROG = "sb3-core-zoo"
#: Commands that get ``--num-threads 1`` unless the option is given (the zoo's default is torch's thread count).
SINGLE_THREAD_COMMANDS = ("train", "enjoy")

#: Command -> (module, function) of RL-Zoo, imported only when used (the plots need matplotlib and pandas).
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("rl_zoo3.train", "train"),
    "enjoy": ("rl_zoo3.enjoy", "enjoy"),
    "plot_train": ("rl_zoo3.plots.plot_train", "plot_train"),
    "plot_from_file": ("rl_zoo3.plots.plot_from_file", "plot_from_file"),
    "all_plots": ("rl_zoo3.plots.all_plots", "all_plots"),
}


def usage() -> str:
    """The top-level help text."""
    return (
        f"usage: {PROG} {{{','.join(COMMANDS)}}} [zoo arguments]\n"
        f"       python -m zoo_plugin {{{','.join(COMMANDS)}}} [zoo arguments]\n\n"
        "RL-Zoo's scripts with sb3_core's algorithms (core, ppo_cvar, trpo_u) and environments registered.\n"
        f"'{PROG} <command> --help' lists the zoo's arguments of a command."
    )


def _gives_num_threads(arguments: Sequence[str]) -> bool:
    """Whether ``--num-threads`` (or an unambiguous abbreviation argparse accepts) is among the arguments."""
    for argument in arguments:
        option = argument.split("=", 1)[0]
        if len(option) > 3 and "--num-threads".startswith(option):
            return True
    return False


def _command(name: str) -> Callable[[], object]:
    module_name, function_name = COMMANDS[name]
    return getattr(importlib.import_module(module_name), function_name)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one RL-Zoo command with the plugin registered.

    The arguments are the zoo's; the one difference is that ``train`` and ``enjoy`` default to
    ``--num-threads 1``.

    :param argv: ``[command, *zoo arguments]``; ``sys.argv[1:]`` when None
    :return: the exit status (2 for a usage error or a bad hyperparameter)
    """
    arguments = list(sys.argv[1:] if argv is None else argv)
    if not arguments or arguments[0] in ("-h", "--help"):
        print(usage())
        return 0 if arguments else 2
    command, rest = arguments[0], arguments[1:]
    if command not in COMMANDS:
        print(f"{PROG}: unknown command {command!r}, use one of {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    if command in SINGLE_THREAD_COMMANDS and not _gives_num_threads(rest):
        # Tiny recurrent networks: torch's intra-op threads cost more than they give on CPU (about 10x slower on
        # a busy 2-core machine); --num-threads -1 restores torch's default
        rest = [*rest, "--num-threads", "1"]
    register()
    try:
        function = _command(command)
    except ModuleNotFoundError as error:
        # The plots need seaborn, matplotlib and pandas, which neither rl_zoo3 nor sb3_core install by default
        message = f"{PROG} {command}: error: RL-Zoo's {command} needs {error.name!r}: pip install {error.name}"
        print(message, file=sys.stderr)
        return 1
    # The zoo's scripts parse sys.argv; the program name shows in their usage lines
    sys.argv = [f"{PROG} {command}", *rest]
    try:
        function()
    except HyperparameterError as error:
        print(f"{PROG} {command}: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
