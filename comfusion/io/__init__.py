"""C3D in: the layout check before ezc3d, the reader, and the Trial type (SI units, lab frame)."""
