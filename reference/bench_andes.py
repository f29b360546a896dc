#!/usr/bin/env python3
"""Time ANDES 2.0.0 on the run `cargo bench -p plant-sim` times for plant-sim:
NE-39, classical machines (GENCLS), Table II fault 1, 5 s at a fixed 1 ms
step (implicit trapezoid, ANDES's default method), power flow included.
Kept out of CI; the figure goes into docs/performance.md by hand.

    /tmp/andes-venv/bin/python reference/bench_andes.py            # GENCLS
    /tmp/andes-venv/bin/python reference/bench_andes.py controls   # GENROU + IEEET1 + TGOV1
    /tmp/andes-venv/bin/python reference/bench_andes.py tiled      # the same, NE-39 x 51
    /tmp/andes-venv/bin/python reference/bench_andes.py npcc       # ANDES's npcc, a fault and a trip

`tiled` writes NE-39 x 51 (1,989 buses, 510 machines) as RAW/DYR to /tmp the
way plant_sim::synthetic::tiled builds it: copy k's buses are 100 k + 1..39,
neighbouring copies tied by two lines (16-16 and 26-4, r 0.001, x 0.02,
b 0.2 pu), only copy 0 keeps its slack bus (the others' bus 31 becomes PV
at its scheduled output), each copy with ne39_controls.dyr's GENROU,
IEEET1 and TGOV1 records. `cargo bench -p plant-sim -- controls` runs this
and prints ANDES's time next to ours when ANDES_PYTHON names a Python with
andes==2.0.0.
"""
import sys
import pathlib
import time

import andes

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "plant-sim/tests/data"
andes.config_logger(stream_level=40)

COPIES, OFFSET = 51, 100


def tiled(copies):
    """NE-39 x `copies` as RAW and DYR files in /tmp (see the docstring)."""
    raw = (DATA / "ne39.raw").read_text().splitlines()
    head, rest = raw[:3], raw[3:]
    sections, cur = [], []
    for line in rest:
        if line.startswith("0 /") or line.strip() == "Q":
            sections.append((cur, line))
            cur = []
        else:
            cur.append(line)
    tail = cur
    names = ["bus", "load", "shunt", "gen", "branch", "transformer"]
    out = list(head)
    for si, (lines, end) in enumerate(sections):
        kind = names[si] if si < len(names) else None
        for k in range(copies if kind else 1):
            off = OFFSET * k
            i = 0
            while i < len(lines):
                f = lines[i].split(",")
                if kind in ("bus", "load", "shunt", "gen"):
                    f[0] = str(int(f[0]) + off)
                    if kind == "bus" and k > 0 and f[3].strip() == "3":
                        f[3] = "2"
                    out.append(",".join(f))
                    i += 1
                elif kind == "branch":
                    f[0], f[1] = str(int(f[0]) + off), str(int(f[1]) + off)
                    out.append(",".join(f))
                    i += 1
                elif kind == "transformer":
                    f[0], f[1] = str(int(f[0]) + off), str(int(f[1]) + off)
                    out.append(",".join(f))
                    out.extend(lines[i + 1:i + 4])
                    i += 4
                else:
                    out.append(lines[i])
                    i += 1
            if kind == "branch" and k + 1 < copies:
                for a, b in [(16, 16), (26, 4)]:
                    out.append(f"{off + a},{off + OFFSET + b},'1 ',0.001000,0.020000,0.200000,0.0,0.0,0.0,0.0,0.0,0.0,0.0,1,1,0.0,1,1.0")
        out.append(end)
    out.extend(tail)
    dyr = []
    src = (DATA / "ne39_controls.dyr").read_text()
    import re
    records = [r.strip() for r in re.findall(r"[^/]*/", src) if r.strip()]
    for k in range(copies):
        for r in records:
            bus, rest_ = r.split(None, 1)
            dyr.append(f"{int(bus) + OFFSET * k} {rest_}")
    raw_path, dyr_path = pathlib.Path(f"/tmp/ne39x{copies}.raw"), pathlib.Path(f"/tmp/ne39x{copies}.dyr")
    raw_path.write_text("\n".join(out) + "\n")
    dyr_path.write_text("\n".join(dyr) + "\n")
    return raw_path, dyr_path


# Constant-impedance loads, a fixed 1 ms trapezoid step, no stop at 180 degrees.
OPTIONS = ["PQ.pq2z=0", "PQ.p2p=0", "PQ.p2i=0", "PQ.p2z=1", "PQ.q2q=0", "PQ.q2i=0",
           "PQ.q2z=1", "TDS.tstep=1e-3", "TDS.fixt=1", "TDS.shrinkt=0", "TDS.criteria=0"]
CASE = sys.argv[1] if len(sys.argv) > 1 else "gencls"
if CASE == "npcc":
    # ANDES's shipped npcc (RAW v32 + npcc_full.dyr, unedited), a fault at
    # bus 4 from 0.5 s to 0.6 s and branch 4-5 opened at 0.6 s, 5 s at 1 ms:
    # what `cargo bench -p plant-sim -- events` times for plant-sim.
    cases = pathlib.Path(andes.__file__).parent / "cases/npcc"
    t0 = time.perf_counter()
    ss = andes.load(str(cases / "npcc.raw"), addfile=str(cases / "npcc_full.dyr"), setup=False, no_output=True,
                    default_config=True,
                    config_option=OPTIONS)
    ss.add("Fault", {"bus": 4, "tf": 0.5, "tc": 0.6, "rf": 0.0, "xf": 1e-4})
    line = [i for i, a, b in zip(ss.Line.idx.v, ss.Line.bus1.v, ss.Line.bus2.v) if {a, b} == {4, 5}][0]
    ss.add("Toggle", {"model": "Line", "dev": line, "t": 0.6})
    ss.setup()
    t1 = time.perf_counter()
    ss.PFlow.run()
    ss.TDS.config.tf = 5.0
    ss.TDS.run()
    t2 = time.perf_counter()
    print(f"load+setup {t1 - t0:.3f} s, power flow + 5 s simulation {t2 - t1:.3f} s (reached {ss.dae.t:.3f} s)")
    print(f"ANDES 2.0.0 npcc, 5 s at 1 ms: best {t2 - t1:.3f} s (power flow + simulation)")
    sys.exit(0)
if CASE == "tiled":
    RAW, DYR_PATH = tiled(COPIES)
else:
    RAW = DATA / "ne39.raw"
    DYR_PATH = DATA / {"gencls": "ne39_gencls.dyr", "controls": "ne39_controls.dyr", "pss": "ne39_pss.dyr"}[CASE]
best = None
for rep in range(3 if CASE == "gencls" else 1):
    t0 = time.perf_counter()
    ss = andes.load(str(RAW), addfile=str(DYR_PATH), setup=False, no_output=True,
                    default_config=True,
                    config_option=OPTIONS)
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
    if CASE == "tiled":
        print(f"machines: {ss.GENROU.n} GENROU, {ss.IEEET1.n} IEEET1, {ss.TGOV1.n} TGOV1; buses {ss.Bus.n}")
print(f"ANDES 2.0.0 NE-39 {CASE}, 5 s at 1 ms: best {best:.3f} s (power flow + simulation)")
