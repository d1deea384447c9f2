"""fleet.gcs"""
