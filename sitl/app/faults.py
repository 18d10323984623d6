"""The SITL's fault schedule: which injected faults are active at a simulation time.
The grammar of a fault spec is the contract's (contract/faults.py); the SITL loop applies
what is active."""
from __future__ import annotations

from contract.faults import Fault


class Schedule:
    def __init__(self, faults: list[Fault]):
        self.faults = list(faults)
        self._fired: set[int] = set()
        self._anchors: dict[str, float] = {}     # anchor event -> when it first happened

    def saw(self, event_kind: str, t_s: float) -> None:
        """A world event happened (``liftoff``): faults anchored to it are timed from its first time."""
        self._anchors.setdefault(event_kind, t_s)

    def _anchor_t(self, f: Fault) -> float | None:
        return self._anchors.get(f.anchor) if f.anchor else 0.0

    def active(self, kind: str, t_s: float) -> bool:
        if not self.faults:            # the common case, asked several times a step
            return False
        return any(f.kind == kind and f.active(t_s, self._anchor_t(f)) for f in self.faults)

    def fire_once(self, kind: str, t_s: float) -> bool:
        """True exactly once, at the first step at or after a one-shot fault's start."""
        if not self.faults:
            return False
        for i, f in enumerate(self.faults):
            a = self._anchor_t(f)
            if f.kind == kind and a is not None and t_s >= f.start_s + a and i not in self._fired:
                self._fired.add(i)
                return True
        return False
