"""Metrics against ground truth and the validation harness that compares the estimators."""
