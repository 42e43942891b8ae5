# sandrubber cross-check, YADE 2023.02a: run as `yade -n -x mini_shear.py state.json` in a scratch folder.
# Case 9: the shear stage of a mini direct shear: a specimen prepared and consolidated by sandrubber, the lower
# half of the split cylinder moving in +x, the top plate held at the normal stress by the PI servo of state.json
# `servo`; rings and rim faces as facet polygons (state.json `yade.rings`); statistical, one run per seed.
# Builds the state exported by `sandrubber crosscheck` and writes yade_history.csv, series.pvd + vtk/,
# yade_checks.json; the scene, the mapping of our laws, the servo and the probes are in sandrubber_yade.py.
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sandrubber_yade  # noqa: E402

sandrubber_yade.main("mini_shear")
