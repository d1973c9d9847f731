"""Files and layouts: case files, the result Dataset, netCDF archives, LAMMPS decks and
dumps, progress lines.  Nothing here computes physics."""
