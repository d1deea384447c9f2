"""The fleet's MAVLink dialect (``fleet.xml``) and the compact state codec built on it."""
