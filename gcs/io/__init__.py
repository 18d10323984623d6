"""I/O adapters: the vehicle link, mocap sources, flight logs and the one clock."""
