"""Fusion: the complementary filter, data-driven crossovers from error spectra, Kalman filters."""
