"""fleet.worker"""
