"""fleet: a peer-to-peer Zenoh runtime for a team of PX4 drones (the RISCuer system, rebuilt)."""

__version__ = "0.1.0"
