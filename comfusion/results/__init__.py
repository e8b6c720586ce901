"""The output contract and its writers (CSV, HDF5, C3D copy, provenance) and readers."""
