"""fleet.mavlink"""
