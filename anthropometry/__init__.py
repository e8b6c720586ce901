"""Data package: anthropometric tables and marker-set definitions, installed as ``comfusion.anthropometry``.

Only data lives here; ``comfusion.tables`` and ``comfusion.markersets`` read it.
"""
