"""The contract between the ground station and the vehicle: only what both ends of the wire agree on.

Frames and units, MAVLink system/component ids and mode numbers, mocap rigid-body ids and
the mocap message encoding, MAVLink 2 signing, the one receive-parse-verify loop, the
lockstep channel and the fault-spec grammar. ``gcs`` and ``sitl`` both import this package
and never each other (enforced by the import-linter contracts in ``pyproject.toml``).
"""
