"""The SITL's fault schedule: which injected faults are active at a simulation time.
The grammar of a fault spec is the contract's (contract/faults.py); the SITL loop applies
what is active."""
from __future__ import annotations

from contract.faults import Fault


class Schedule:
    def __init__(self, faults: list[Fault]):
        self.faults = list(faults)
        self._fired: set[int] = set()

    def active(self, kind: str, t_s: float) -> bool:
        return any(f.kind == kind and f.active(t_s) for f in self.faults)

    def fire_once(self, kind: str, t_s: float) -> bool:
        """True exactly once, at the first step at or after a one-shot fault's start."""
        for i, f in enumerate(self.faults):
            if f.kind == kind and t_s >= f.start_s and i not in self._fired:
                self._fired.add(i)
                return True
        return False
