"""fleet.mission"""
