"""Synthetic trials with ground truth: configuration, true body, motion designs, plates,
markers, files.
"""
