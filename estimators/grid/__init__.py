"""The grid family: histogram (grid) localisation on a pose lattice."""
