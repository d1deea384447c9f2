"""The fleet's wire: every message that crosses a zenoh key or the local socket, in one place.

``messages`` (daemons, workers, ground stations), ``zone`` (the drop-zone lease), ``work`` (work
sharing); ``codec`` is the one encoding path of all three, and ``checks`` the identity and replay
checks every family gets (docs/security.md, "one wire layer").  The compact state is MAVLink
(:mod:`fleet.mavlink.state`), signed, with its own timestamp check.  No I/O.
"""
