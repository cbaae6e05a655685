"""SB3 callbacks that receive CORE's gate decisions."""

from __future__ import annotations

import json
import os
import warnings
from typing import IO, Any

from stable_baselines3.common.callbacks import BaseCallback

from sb3_core.common.files import atomic_write_text
from sb3_core.common.records import GateRecord


class GateCallback(BaseCallback):
    """Base class of callbacks with a gate hook.

    CORE calls :meth:`on_gate_decision` after every decision, with the :class:`GateRecord`. Returning False
    stops training after the current iteration, as ``_on_step`` returning False does for SB3.
    """

    def _on_step(self) -> bool:
        return True

    def on_gate_decision(self, record: GateRecord) -> bool:
        return self._on_gate_decision(record)

    def _on_gate_decision(self, record: GateRecord) -> bool:
        return True


class GateLogCallback(GateCallback):
    """Write every gate decision as one JSON line, flushed and fsynced at once (readable while training runs).

    :param path: the JSONL file of this run; parent folders are created
    :param append: append to an existing file instead of starting it anew when training starts; a torn last
        line (a run killed mid-write) is removed first, with a warning, so that the file stays valid JSONL
    :param resume: continue the log of a run resumed from a checkpoint (implies ``append``): the records of
        iterations after the resumed model's ``gate_iteration`` (written after its checkpoint, redone now) are
        removed too, with a warning, so the log equals that of an uninterrupted run
    :param verbose: verbosity level
    """

    def __init__(
        self, path: str | os.PathLike[str], append: bool = False, resume: bool = False, verbose: int = 0
    ) -> None:
        super().__init__(verbose)
        self.path = os.fspath(path)
        self.append = append or resume
        self.resume = resume
        self._file: IO[str] | None = None
        self._started = False

    def _on_training_start(self) -> None:
        os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
        # A second learn() call on the same callback continues the same file
        continuing = self.append or self._started
        if continuing and not self._started and os.path.exists(self.path):
            self._repair()
        mode = "a" if continuing else "w"
        self._file = open(self.path, mode, encoding="utf-8")  # noqa: SIM115  (kept open while training)
        self._started = True

    def _repair(self) -> None:
        """Drop a torn last line and, when resuming, the records the resumed model will write again."""
        with open(self.path, encoding="utf-8") as fh:
            text = fh.read()
        lines = text.split("\n")
        # The text after the last newline is a line the writer did not finish
        torn = lines.pop() if lines else ""
        kept = [line for line in lines if line.strip()]
        missing_newline = False
        if torn.strip() and _is_json(torn):
            # Complete, only its newline is missing: keep it
            kept.append(torn)
            torn, missing_newline = "", True
        dropped = 0
        last_iteration = getattr(self.model, "gate_iteration", None) if self.resume else None
        if last_iteration is not None:
            before = len(kept)
            kept = [line for line in kept if json.loads(line).get("iteration", 0) <= last_iteration]
            dropped = before - len(kept)
        if not torn.strip() and not dropped and not missing_newline:
            return
        atomic_write_text(self.path, "".join(line + "\n" for line in kept))
        if torn.strip():
            warnings.warn(f"{self.path}: removed a torn last line (a run killed mid-write): {torn[:80]!r}")
        if dropped:
            warnings.warn(
                f"{self.path}: removed {dropped} record(s) after iteration {last_iteration}, written after the "
                "checkpoint the run resumes from (they are decided again)"
            )

    def _on_gate_decision(self, record: GateRecord) -> bool:
        if self._file is None:
            self._on_training_start()
        assert self._file is not None
        self._file.write(json.dumps(record.to_dict()) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        return True

    def _on_training_end(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class StopOnRollbacksCallback(GateCallback):
    """Stop training after ``max_consecutive`` rollbacks in a row (an example of a gate hook that stops).

    :param max_consecutive: consecutive rollbacks tolerated
    """

    def __init__(self, max_consecutive: int = 5, verbose: int = 0) -> None:
        super().__init__(verbose)
        if max_consecutive < 1:
            raise ValueError(f"max_consecutive must be >= 1, got {max_consecutive}")
        self.max_consecutive = max_consecutive
        self.streak = 0

    def _on_gate_decision(self, record: GateRecord) -> bool:
        self.streak = self.streak + 1 if record.decision == "rollback" else 0
        if self.streak >= self.max_consecutive and self.verbose >= 1:
            print(f"Stopping: {self.streak} consecutive rollbacks")
        return self.streak < self.max_consecutive


def _is_json(line: str) -> bool:
    try:
        json.loads(line)
    except json.JSONDecodeError:
        return False
    return True


def read_gate_log(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read a JSONL gate log, skipping a torn last line (a run killed mid-write) with a warning; a bad line
    elsewhere raises ``json.JSONDecodeError``."""
    rows = []
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().split("\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if i >= len(lines) - 2:
                warnings.warn(f"{os.fspath(path)}: skipped a torn last line (a run killed mid-write): {line[:80]!r}")
                continue
            raise
    return rows
