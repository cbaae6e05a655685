"""``python -m sb3_core.evidence <command>``: the evidence package's commands.

sweep SPEC --out RESULTS [--backend local|ray] [--workers N] [--address ADDR]   run (or resume) a sweep
evaluate RESULTS --eval-seeds N --out DIR                                      kept policies on more held-out seeds
report RESULTS [--out DIR]                                                      tables and figures
calibrate RESULTS... --out FILE                                                 fit c_u and c_0
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

COMMANDS = {
    "sweep": "sb3_core.evidence.sweep",
    "evaluate": "sb3_core.evidence.evaluate",
    "report": "sb3_core.evidence.report",
    "calibrate": "sb3_core.evidence.calibrate",
}


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help") or args[0] not in COMMANDS:
        print(__doc__.strip())
        if args and args[0] not in ("-h", "--help"):
            print(f"\nerror: unknown command {args[0]!r}; commands: {list(COMMANDS)}", file=sys.stderr)
            return 2
        return 0
    module = importlib.import_module(COMMANDS[args[0]])
    return int(module.main(args[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
