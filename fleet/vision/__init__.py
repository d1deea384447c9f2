"""fleet.vision"""
