#!/usr/bin/env python3
"""Time ANDES 2.0.0 on the run `cargo bench -p plant-sim` times for plant-sim:
NE-39, classical machines (GENCLS), Table II fault 1, 5 s at a fixed 1 ms
step (implicit trapezoid, ANDES's default method), power flow included.
Kept out of CI; the figure goes into docs/performance.md by hand.

    /tmp/andes-venv/bin/python reference/bench_andes.py            # GENCLS
    /tmp/andes-venv/bin/python reference/bench_andes.py controls   # GENROU + IEEET1 + TGOV1
"""
import sys
import pathlib
import time

import andes

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "plant-sim/tests/data"
andes.config_logger(stream_level=40)

CASE = sys.argv[1] if len(sys.argv) > 1 else "gencls"
DYR = {"gencls": "ne39_gencls.dyr", "controls": "ne39_controls.dyr", "pss": "ne39_pss.dyr"}[CASE]
best = None
for rep in range(3 if CASE == "gencls" else 1):
    t0 = time.perf_counter()
    ss = andes.load(str(DATA / "ne39.raw"), addfile=str(DATA / DYR), setup=False, no_output=True,
                    default_config=True,
                    config_option=["PQ.pq2z=0", "PQ.p2p=0", "PQ.p2i=0", "PQ.p2z=1", "PQ.q2q=0", "PQ.q2i=0",
                                   "PQ.q2z=1", "TDS.tstep=1e-3", "TDS.fixt=1", "TDS.shrinkt=0", "TDS.criteria=0"])
    ss.add("Fault", {"bus": 17, "tf": 0.5, "tc": 0.6, "rf": 0.0, "xf": 1e-4})
    line = [i for i, a, b in zip(ss.Line.idx.v, ss.Line.bus1.v, ss.Line.bus2.v) if {a, b} == {17, 18}][0]
    ss.add("Toggle", {"model": "Line", "dev": line, "t": 0.6})
    ss.setup()
    t1 = time.perf_counter()
    ss.PFlow.run()
    ss.TDS.config.tf = 5.0
    ss.TDS.run()
    t2 = time.perf_counter()
    print(f"run {rep + 1}: load+setup {t1 - t0:.3f} s, power flow + 5 s simulation {t2 - t1:.3f} s")
    best = t2 - t1 if best is None else min(best, t2 - t1)
print(f"ANDES 2.0.0 NE-39 {CASE}, 5 s at 1 ms: best {best:.3f} s (power flow + simulation)")
