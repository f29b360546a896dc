#!/usr/bin/env python3
"""Reference trajectories of NE-39 under the paper's Table II faults from
ANDES, an independent open-source simulator, for plant-sim's tests.

Pinned: andes==2.0.0 (PyPI), Python 3.11. Not run by CI; CI compares
against the CSV files this writes (see reference/README.md).

    python3 -m venv /tmp/andes-venv && /tmp/andes-venv/bin/pip install andes==2.0.0
    /tmp/andes-venv/bin/python reference/andes_ne39.py

Settings (reference/README.md says why each is needed):
- the case is plant-sim/tests/data/ne39.raw + ne39_gencls.dyr, written
  from the built-in case by reference/ne39_to_psse.py: same data;
- GENCLS machines (ra = 0, x'd from ZSORCE on MBASE, H on MBASE, D = 0);
- loads constant impedance in the simulation, no pq2z switch in the
  power flow; power-flow tolerance 1e-10; no Q limits;
- fault: ANDES Fault, 0 + j1e-4 pu, 0.5 s to 0.6 s; line Toggle at 0.6 s;
- implicit trapezoid, fixed step 1e-4 s, tol 1e-8, honest Newton, no stop
  at 180 degrees; switch times re-stored with eps = 1e-7 so each event
  lands on its own time (ANDES otherwise uses pre-event derivatives for
  one step, like delaying the event by tstep/2; switch_dict is cleared
  first, since store_switch_times appends to it).
Output: plant-sim/tests/data/andes_ne39_case{N}.csv, t_s and absolute rotor
angles delta_rad_G1..G10 (60 Hz synchronous frame), every 10 ms, 0.01..5 s.
"""
import pathlib

import andes
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "plant-sim/tests/data"
TABLE_II = {1: (17, (17, 18)), 2: (11, (10, 11)), 3: (22, (21, 22)), 4: (5, (5, 8))}
# Pai order: G1 = bus 39, G2..G9 = buses 31..38, G10 = bus 30.
GEN_BUS = [39, 31, 32, 33, 34, 35, 36, 37, 38, 30]
T_END, SAMPLE = 5.0, 0.01

andes.config_logger(stream_level=30)


def run(case_no):
    bus, (f, t) = TABLE_II[case_no]
    ss = andes.load(
        str(DATA / "ne39.raw"), addfile=str(DATA / "ne39_gencls.dyr"), setup=False, no_output=True,
        default_config=True,
        config_option=["PQ.pq2z=0", "PQ.p2p=0", "PQ.p2i=0", "PQ.p2z=1", "PQ.q2q=0", "PQ.q2i=0", "PQ.q2z=1",
                       "PFlow.tol=1e-10", "TDS.method=trapezoid", "TDS.tstep=1e-4", "TDS.fixt=1",
                       "TDS.shrinkt=0", "TDS.tol=1e-8", "TDS.honest=1", "TDS.criteria=0"])
    ss.add("Fault", {"bus": bus, "tf": 0.5, "tc": 0.6, "rf": 0.0, "xf": 1e-4})
    lines = [i for i, b1, b2 in zip(ss.Line.idx.v, ss.Line.bus1.v, ss.Line.bus2.v) if {b1, b2} == {f, t}]
    assert len(lines) == 1, f"line {f}-{t}: {lines}"
    ss.add("Toggle", {"model": "Line", "dev": lines[0], "t": 0.6})
    ss.setup()
    assert list(ss.GENCLS.D.v) == [0.0] * 10 and max(abs(np.array(ss.GENCLS.ra.v))) == 0.0
    ss.PFlow.run()
    assert ss.PFlow.converged
    ss.TDS.config.tf = T_END
    ss.TDS.init()
    # TDS.init stored the switch times with eps = tstep; store_switch_times
    # adds to switch_dict, so clear it first or the times end up unsorted.
    ss.switch_dict.clear()
    ss.store_switch_times(ss.exist.pflow_tds, eps=1e-7)
    assert np.all(np.diff(ss.switch_times) > 0), ss.switch_times
    ss.TDS.run()
    t = np.array(ss.dae.ts.t)
    gen_bus = list(ss.GENCLS.bus.v)
    cols = [ss.dae.ts.x[:, ss.GENCLS.delta.a[gen_bus.index(b)]] for b in GEN_BUS]
    # ANDES stores steps from t = tstep on (not the initial point).
    # ANDES stores steps from t = tstep on (not the initial point); after
    # each event its fixed-step grid is offset by eps = 1e-7 s, so samples
    # are interpolated linearly between the neighbouring 0.1 ms steps
    # (the offset is 1e-7 s; with angle rates below 10 rad/s and curvature
    # below 100 rad/s^2 the interpolation error is below 1e-6 rad).
    grid = np.round(np.arange(SAMPLE, T_END + SAMPLE / 2, SAMPLE), 9)
    assert np.all(np.diff(t) > 0), "ANDES time stamps must increase"
    keep = np.ones(len(t), dtype=bool)
    out = DATA / f"andes_ne39_case{case_no}.csv"
    with out.open("w") as fh:
        fh.write("t_s," + ",".join(f"delta_rad_G{k + 1}" for k in range(10)) + "\n")
        vals = [np.interp(grid, t[keep], c[keep]) for c in cols]
        for i, tg in enumerate(grid):
            fh.write(f"{tg:.3f}," + ",".join(f"{v[i]:.10f}" for v in vals) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    import sys
    for n in (map(int, sys.argv[1:]) if len(sys.argv) > 1 else TABLE_II):
        run(n)
