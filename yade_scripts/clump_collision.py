# sandrubber cross-check, YADE 2023.02a: run as `yade -n -x clump_collision.py state.json` in a scratch folder.
# Case 5: two asymmetric spinning clumps colliding obliquely; YADE clump frames steered onto ours, our exact mass and inertia imposed, aspherical leapfrog.
# Builds the state exported by `sandrubber crosscheck` and writes yade_history.csv, series.pvd + vtk/,
# yade_checks.json; the scene, the mapping of our laws and the probes are in sandrubber_yade.py.
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sandrubber_yade  # noqa: E402

sandrubber_yade.main("clump_collision")
