# sandrubber cross-check, YADE 2023.02a: run as `yade -n -x clump_deposit.py state.json` in a scratch folder.
# Case 7: 150 clumps (2–4 spheres) deposited in a box of five planes (facets); statistical, one run per seed; YADE clump frames steered onto ours.
# Builds the state exported by `sandrubber crosscheck` and writes yade_history.csv, series.pvd + vtk/,
# yade_checks.json; the scene, the mapping of our laws and the probes are in sandrubber_yade.py.
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sandrubber_yade  # noqa: E402

sandrubber_yade.main("clump_deposit")
