# sandrubber cross-check, YADE 2023.02a: run as `yade -n -x fibre_cantilever.py state.json` in a scratch folder.
# Case 8b: one 7-sphere fibre (parallel bonds as CohFrictPhys, YADE.md section 4), clamped, constant tip force (setPermF).
# Builds the state exported by `sandrubber crosscheck` and writes yade_history.csv, series.pvd + vtk/,
# yade_checks.json; the scene, the mapping of our laws and the probes are in sandrubber_yade.py.
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sandrubber_yade  # noqa: E402

sandrubber_yade.main("fibre_cantilever")
