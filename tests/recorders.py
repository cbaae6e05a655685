"""A gate hook that keeps every record, shared by the tests."""

from __future__ import annotations

from sb3_core import GateCallback


class Recorder(GateCallback):
    """Keeps every GateRecord CORE sends (``records``, in order)."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list = []

    def _on_gate_decision(self, record) -> bool:
        self.records.append(record)
        return True
