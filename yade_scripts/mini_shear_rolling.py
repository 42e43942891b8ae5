# sandrubber, YADE 2023.02a: run as `yade -n -x mini_shear_rolling.py state.json MU_R` in a scratch folder.
# Case 9 (mini_shear.py) with rolling resistance on every contact of the sand: PFC rrlinear, kr = ks*Rbar^2,
# |M| <= MU_R*Rbar*|Fn| (Rbar = r1*r2/(r1 + r2) between spheres, r against a wall), through the moment law of
# CohFrictPhys on non-cohesive contacts; MU_R = 0 gives the same laws with a zero moment. Used to make a
# YADE measurement (reference/mini_shear_rolling/) that our model without rolling resistance is compared with.
# Writes yade_history.csv, series.pvd + vtk/, yade_checks.json ("rolling": the constants set); the scene,
# the mapping of our laws, the servo and the probes are in sandrubber_yade.py.
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sandrubber_yade  # noqa: E402

if len(sys.argv) < 3:
    sandrubber_yade.fail("usage: yade -n -x mini_shear_rolling.py state.json MU_R")
try:
    MU_R = float(sys.argv[2])
except ValueError:
    MU_R = float("nan")
if not (MU_R >= 0.0 and MU_R < 10.0):
    sandrubber_yade.fail("MU_R: expected a rolling friction coefficient in [0, 10), got %r" % sys.argv[2])

# fix_every: steps between the passes that give new contacts their exact kr and limit (a new contact's
# moment law runs with the material-level values of rolling_material for at most that long).
sandrubber_yade.main("mini_shear", rolling={"mu_r": MU_R, "materials": ["sand"], "fix_every": 20})
