# sandrubber bench, YADE 2023.02a: run as `yade -jN -n -x bench.py state.json` in a scratch folder.
# Builds the state exported by `sandrubber bench` with the scene of sandrubber_yade.py (same materials,
# facets for planes, clumps, damping, gravity), removes the probe PyRunner (the bench records nothing),
# sets the collider's sweep distance so a pair is a candidate within the same search distance as ours
# (verletDist = skin/2 per body: two boxes meet when the gap is below the skin), runs a few warm-up
# steps, then times `steps` steps and prints one line:
#   sandrubber_bench: steps N spheres S seconds T interactions I real R
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sandrubber_yade  # noqa: E402
from sandrubber_yade import O, PyRunner, InsertionSortCollider  # noqa: E402

path = sys.argv[1] if len(sys.argv) > 1 else "state.json"
st = sandrubber_yade.load_state(path)
skin = float(os.environ.get("SANDRUBBER_SKIN", "0"))
warm = int(os.environ.get("SANDRUBBER_WARMUP", "20"))
case = sandrubber_yade.Case(st)
O.engines = [e for e in O.engines if not isinstance(e, PyRunner)]
for e in O.engines:
    if isinstance(e, InsertionSortCollider) and skin > 0:
        e.verletDist = 0.5 * skin
O.run(warm, True)
t0 = time.time()
O.run(st["steps"], True)
dt = time.time() - t0
real = sum(1 for i in O.interactions if i.isReal)
print("sandrubber_bench: steps %d spheres %d seconds %.6f interactions %d real %d"
      % (st["steps"], len(st["spheres"]), dt,
         len(O.interactions), real))
