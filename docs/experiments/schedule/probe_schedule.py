import lmstar
import sys
rows = []
for mp in ("random-32-32-20", "room-32-32-4", "maze-32-32-4"):
    for N in (20, 30, 40):
        g, s, t = lmstar.load_instance(lmstar.data_path(mp + ".map"), lmstar.data_path(mp + "-random-1.scen"), N)
        res = {}
        for name, sched in (("default", None), ("1.5,1.1,1", (1.5, 1.1, 1.0)), ("1.1,1", (1.1, 1.0))):
            r = lmstar.solve(g, s, t, planner="odrmstar", anytime=True, time_limit=float(sys.argv[1]),
                             options=lmstar.PolicyOptions(schedule=sched) if sched else None)
            res[name] = (r.status, r.proven_bound, r.sum_of_loss)
        print(mp, N, res, flush=True)
