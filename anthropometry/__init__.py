"""Data package: anthropometric tables and marker sets, installed as ``comfusion.anthropometry``.

Only data lives here; ``comfusion.tables`` and ``comfusion.markersets`` read it.
"""
