"""The reach screen (``CellEvaluator.reach_directions``) against its loop of coal calls, one process.

    nice -n 10 .venv/bin/python benchmarks/screen_ab.py

At random bases 0.2-0.8 m from the target of three empty scenes (the JACO round a bottle, the UR5 round
a 4.5 cm box turned 0.39 rad, the Panda round a bottle), the code's screen and the loop it replaced
(every candidate pre-grasp to coal in turn) on the same evaluator, alternately: how many bases give
other directions (must be 0) and the CPU milliseconds a screen of each.
"""

import time
import numpy as np
from ease_of_reach.scene import load_default_scene, scene_from_dict
from ease_of_reach.exact import ExactOptions
from ease_of_reach.exact.engine import evaluator_for

def old_reach(ev, p):
    ev.set_base(p)
    home = ev.home(p)
    if home is None:
        return []
    ev._bearing = ev.bearing_to_base(p)
    sol = ev.ik.solve(ev._base_poses(p, list(range(len(ev.columns))))[:, 0], q_ref=home)
    counted = set()
    for c, (k, roll) in enumerate(ev.columns):
        if k in counted or not sol.ok[c].any() or not ev.target_fits(k, roll):
            continue
        if any(not ev.checker.in_collision(sol.q[c, b]) for b in np.flatnonzero(sol.ok[c]).tolist()):
            counted.add(k)
    return sorted(int(k) for k in counted)

def run(arm, target=None, n=150):
    d = load_default_scene().to_dict()
    if arm: d["arm"] = {"name": arm}
    if target: d["target"] = target
    sc = scene_from_dict(d).empty()
    o = ExactOptions()
    ev = evaluator_for(sc.to_dict(), o.to_dict(), sc.file_hashes())
    rng = np.random.default_rng(1)
    bases = [(r * np.cos(a), r * np.sin(a)) for r, a in zip(rng.uniform(0.2, 0.8, n), rng.uniform(-np.pi, np.pi, n))]
    ps = [ev.base_world(*b) for b in bases]
    for p in ps[:5]: ev.reach_directions(p); old_reach(ev, p)
    diff = 0; t_old = t_new = 0.0
    for p in ps:
        t0 = time.process_time(); a = old_reach(ev, p); t1 = time.process_time(); b = ev.reach_directions(p); t2 = time.process_time()
        t_old += t1 - t0; t_new += t2 - t1
        diff += a != b
    print(arm or "jaco", target and target.get("shape", "cyl"), "differ", diff, "of", n, f"old {t_old/n*1e3:.2f} ms new {t_new/n*1e3:.2f} ms")

if __name__ == "__main__":
    run(None, {"position": [0, 0], "radius": 0.032, "height": 0.16})
    run("ur5", {"shape": "box", "position": [0, 0], "size": [0.045, 0.045, 0.12], "yaw": 0.39})
    run("panda", {"position": [0, 0], "radius": 0.032, "height": 0.16}, n=60)
