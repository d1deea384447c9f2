"""fleet.consensus"""
