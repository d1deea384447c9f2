"""fleet.peer"""
