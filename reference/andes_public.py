#!/usr/bin/env python3
"""Reference trajectories of ANDES's own shipped PSS/E cases, run as they
ship (RAW and DYR unedited), for plant-sim's public-case tests
(plant-sim/tests/reference.rs, `public_cases_match_andes`).

Pinned: andes==2.0.0 (PyPI). Not run by CI; CI compares against the CSV
this writes.

    python3 -m venv /tmp/andes-venv && /tmp/andes-venv/bin/pip install andes==2.0.0
    /tmp/andes-venv/bin/python reference/andes_public.py

kundur: kundur.raw (RAW v32) + kundur_full.dyr (GENROU, EXDC2 with E1 = 0,
TGOV1, and the file's own event record "Line 'Toggle' Line_8 2.0", which
ANDES applies: branch 8-9 circuit 1 opens at 2.0 s; plant-sim lists the
record as not PSS/E and the test opens the branch itself). Added here: a
three-phase fault at bus 7 (0 + j1e-4 pu) from 1.0 s to 1.1 s. Loads as
constant impedance (as plant-sim). 10 s, trapezoid at 0.25 ms with the
settings of reference/andes_controls.py.
Output: plant-sim/tests/data/andes_kundur.csv, t_s, delta_rad_G1..G4,
omega_pu_G1..G4 (G in RAW generator order) every 10 ms; with `noexc`,
the same with plant-sim/tests/data/kundur_no_exciters.dyr (kundur_full.dyr
without its EXDC2 records) into andes_kundur_no_exciters.csv, which
separates the exciters' difference of definitions from the rest; with
`events`, the no-exciter case with the branch reclosed at 4.0 s and the
generator at bus 4 tripped at 6.0 s (ANDES Toggle records) into
andes_kundur_events.csv.
"""
import pathlib

import andes
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "plant-sim/tests/data"
CASES = pathlib.Path(andes.__file__).parent / "cases"
T_END, SAMPLE, TSTEP = 10.0, 0.01, 2.5e-4
# kundur_full.dyr's GENROU record at bus 4 (ANDES names devices from the DYR
# in record order: GENROU_1..GENROU_4 for buses 1..4).
GEN_AT_BUS_4 = "GENROU_4"


def raw_generator_buses(raw):
    """The generator records' bus numbers, in file order."""
    lines = raw.read_text().splitlines()
    sec, buses = 0, []
    for line in lines[3:]:
        f = line.split("/")[0].replace(",", " ").split()
        if f == ["0"]:
            sec += 1
            continue
        if sec == 3 and f:
            buses.append(int(f[0]))
        if sec > 3:
            break
    return buses


def write_csv(out, t, cols_d, cols_w):
    """Angles and speeds (G in RAW order) every SAMPLE s, interpolated."""
    n = len(cols_d)
    grid = np.round(np.arange(SAMPLE, T_END + SAMPLE / 2, SAMPLE), 9)
    with out.open("w") as fh:
        fh.write("t_s," + ",".join(f"delta_rad_G{k + 1}" for k in range(n)) + ","
                 + ",".join(f"omega_pu_G{k + 1}" for k in range(n)) + "\n")
        vals = [np.interp(grid, t, c) for c in cols_d + cols_w]
        for i, tg in enumerate(grid):
            fh.write(f"{tg:.3f}," + ",".join(f"{v[i]:.10f}" for v in vals) + "\n")
    print("wrote", out)


def run(raw, dyr, out, fault_bus, t_fault, t_clear, more=False):
    ss = andes.load(
        str(raw), addfile=str(dyr), setup=False, no_output=True, default_config=True,
        config_option=["PQ.pq2z=0", "PQ.p2p=0", "PQ.p2i=0", "PQ.p2z=1", "PQ.q2q=0", "PQ.q2i=0", "PQ.q2z=1",
                       "PFlow.tol=1e-10", "TDS.method=trapezoid", f"TDS.tstep={TSTEP}", "TDS.fixt=1",
                       "TDS.shrinkt=0", "TDS.tol=1e-8", "TDS.honest=1", "TDS.criteria=0"])
    ss.add("Fault", {"bus": fault_bus, "tf": t_fault, "tc": t_clear, "rf": 0.0, "xf": 1e-4})
    if more:
        # Reclose the file's tripped branch 8-9 at 4.0 s (a Toggle flips
        # it back), and trip the generator at bus 4 at 6.0 s.
        ss.add("Toggle", {"model": "Line", "dev": "Line_8", "t": 4.0})
        ss.add("Toggle", {"model": "GENROU", "dev": GEN_AT_BUS_4, "t": 6.0})
    ss.setup()
    k = list(ss.Line.idx.v).index("Line_8")
    assert (ss.Line.bus1.v[k], ss.Line.bus2.v[k]) == (8, 9), "the file's Toggle is branch 8-9 circuit 1"
    ss.PFlow.run()
    assert ss.PFlow.converged
    ss.TDS.config.tf = T_END
    ss.TDS.init()
    ss.switch_dict.clear()
    ss.store_switch_times(ss.exist.pflow_tds, eps=1e-7)
    ss.TDS.run()
    t = np.array(ss.dae.ts.t)
    cols_d, cols_w = [], []
    for b in raw_generator_buses(raw):
        buses = list(ss.GENROU.bus.v)
        i = buses.index(b)
        cols_d.append(ss.dae.ts.x[:, ss.GENROU.delta.a[i]])
        cols_w.append(ss.dae.ts.x[:, ss.GENROU.omega.a[i]])
    write_csv(out, t, cols_d, cols_w)


def static_order(ss):
    """ANDES's synchronous machines in RAW generator order (in service)."""
    gens = []
    for model in (ss.PV, ss.Slack):
        for i, idx in enumerate(model.idx.v):
            if model.u.v[i] != 0:
                gens.append(idx)
    gens.sort()
    out = []
    for g in gens:
        for syn in (ss.GENROU, ss.GENCLS):
            if g in list(syn.gen.v):
                out.append((syn, list(syn.gen.v).index(g)))
                break
        else:
            raise SystemExit(f"no machine for static generator {g}")
    return out


def run_public(name, raw, dyr, fault_bus, t_fault, t_clear, trip=None, t_trip=None, exact=True, tstep=2.5e-4,
               xf=1e-4):
    """A shipped case as it ships, with a fault and (optionally) a branch
    (FROM, TO) opened at t_trip. Writes andes_<name>.csv."""
    ss = andes.load(
        str(raw), addfile=str(dyr), setup=False, no_output=True, default_config=True,
        config_option=["PQ.pq2z=0", "PQ.p2p=0", "PQ.p2i=0", "PQ.p2z=1", "PQ.q2q=0", "PQ.q2i=0", "PQ.q2z=1",
                       "PFlow.tol=1e-10", "TDS.method=trapezoid", f"TDS.tstep={tstep}", "TDS.fixt=1",
                       "TDS.shrinkt=1", "TDS.tol=1e-8", "TDS.honest=0", "TDS.criteria=0"])
    ss.add("Fault", {"bus": fault_bus, "tf": t_fault, "tc": t_clear, "rf": 0.0, "xf": xf})
    if trip is not None:
        k = [i for i in range(ss.Line.n)
             if {ss.Line.bus1.v[i], ss.Line.bus2.v[i]} == set(trip)][0]
        ss.add("Toggle", {"model": "Line", "dev": ss.Line.idx.v[k], "t": t_trip})
    ss.setup()
    ss.PFlow.run()
    assert ss.PFlow.converged
    # Before the simulation: its start takes the static generators out of
    # service (the machines replace them).
    order = static_order(ss)
    ss.TDS.config.tf = T_END
    ss.TDS.init()
    if exact:
        # Each event on its own time (reference/andes_ne39.py says why).
        # On ieee14 and wecc ANDES's Newton fails on the 1e-7 s steps this
        # makes (on ieee14 with or without the file's Toggles), so there its
        # default switch times stand (the event's first step uses pre-event
        # derivatives, about tstep/2 of delay).
        ss.switch_dict.clear()
        ss.store_switch_times(ss.exist.pflow_tds, eps=1e-7)
    ss.TDS.run()
    assert abs(ss.dae.t - T_END) < 1e-9, f"{name}: ANDES stopped at {ss.dae.t} s"
    t = np.array(ss.dae.ts.t)
    cols_d = [ss.dae.ts.x[:, syn.delta.a[i]] for syn, i in order]
    cols_w = [ss.dae.ts.x[:, syn.omega.a[i]] for syn, i in order]
    write_csv(DATA / f"andes_{name}.csv", t, cols_d, cols_w)


# The shipped PSS/E cases with a fault and a trip of a meshed branch next to
# it (ieee14: its own DYR Toggles open and reclose its first branch at 1.0 s
# and 1.1 s; the fault is added at 2.0 s). (name, raw, dyr, fault bus,
# fault on, clearing, branch tripped at clearing or None, exact switch
# times, fault reactance pu).
# wecc: a fault at bus 4 with 4-16 tripped loses synchronism in ANDES and
# in plant-sim alike (no comparison after that); at bus 13 ANDES stops at
# the fault (its Newton fails). At bus 18 a bolted fault (xf = 1e-4) is never
# cleared for ANDES 2.0.0's G6 (bus 14, behind 15-18): cleared at 1.03 s
# or at 1.1 s, with or without 18-24 opened, its speed follows the same
# curve to five digits (1.00239 pu at 1.05 s, 1.0048 at 1.1 s, 1.0536 at
# 2 s) and it slips poles, while with xf = 0.05 it recovers; so bus 18
# through xf = 0.05 pu, 18-24 opened at clearing (docs/psse.md).
PUBLIC = [
    ("ieee14", "ieee14/ieee14.raw", "ieee14/ieee14.dyr", 4, 2.0, 2.1, None, False, 1e-4),
    ("wecc", "wecc/wecc.raw", "wecc/wecc_full.dyr", 18, 1.0, 1.1, (18, 24), False, 0.05),
    ("npcc", "npcc/npcc.raw", "npcc/npcc_full.dyr", 4, 1.0, 1.1, (4, 5), True, 1e-4),
    # The classical (GENCLS) variants ANDES ships: kundur's with its own
    # Toggle of line 8 (8-9) at 2.0 s, wecc's as wecc's full case.
    ("kundur_gencls", "kundur/kundur.raw", "kundur/kundur_gencls.dyr", 7, 1.0, 1.1, None, True, 1e-4),
    ("wecc_gencls", "wecc/wecc.raw", "wecc/wecc_gencls.dyr", 18, 1.0, 1.1, (18, 24), False, 0.05),
]
# Nordic 44 (nordic44/N44_BC.raw + N44_BC.dyr) is not here: ANDES 2.0.0's
# power flow of it does not converge ("Power flow failed after 102
# iterations", with PFlow.tol 1e-6 or 1e-8 and 100 iterations; six slack
# generators on bus 3300), besides ANDES having no IEEET2 or STAB2A ("Models
# not yet supported") and reading GENSAL records as GENROU with x'q = x'd,
# T'qo = T'do (its psse-dyr.yaml).


def public(names):
    for name, raw, dyr, bus, on, off, trip, exact, xf in PUBLIC:
        if names and name not in names:
            continue
        run_public(name, CASES / raw, CASES / dyr, bus, on, off, trip, off if trip else None, exact, xf=xf)


if __name__ == "__main__":
    import sys
    if sys.argv[1:2] == ["public"]:
        public(sys.argv[2:])
    elif sys.argv[1:] == ["events"]:
        run(CASES / "kundur/kundur.raw", DATA / "kundur_no_exciters.dyr", DATA / "andes_kundur_events.csv", 7, 1.0, 1.1,
            more=True)
    elif sys.argv[1:] == ["noexc"]:
        run(CASES / "kundur/kundur.raw", DATA / "kundur_no_exciters.dyr", DATA / "andes_kundur_no_exciters.csv", 7, 1.0, 1.1)
    else:
        run(CASES / "kundur/kundur.raw", CASES / "kundur/kundur_full.dyr", DATA / "andes_kundur.csv", 7, 1.0, 1.1)
