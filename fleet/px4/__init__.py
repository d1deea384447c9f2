"""fleet.px4"""
