#!/usr/bin/env python3
"""Write the built-in NE-39 case (plant-sim/cases/ne39.toml) as PSS/E v33
RAW + DYR fixtures, so that the RAW/DYR input path and other simulators
(ANDES) read exactly the same data.

Outputs, in plant-sim/tests/data/:
  ne39.raw         buses, loads, generators (ZSORCE = ra + j x'd on MBASE),
                   lines, two-winding transformers (CW = CZ = CM = 1)
  ne39_gencls.dyr  GENCLS for every machine (classical model)
  ne39_genrou.dyr  GENROU for G1..G9 and GENSAL for G10 (its q-axis has no
                   transient circuit), with the subtransient data of the
                   machine source (datane_hiskens.m); the project runs them
                   as two-axis machines.

Run from the repository root: python3 reference/ne39_to_psse.py
Needs only the Python standard library (3.11+, tomllib).
"""
import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parent.parent
case = tomllib.loads((ROOT / "plant-sim/cases/ne39.toml").read_text())
out = ROOT / "plant-sim/tests/data"

# Subtransient data (machine base) of the machine source, needed only by the
# GENROU/GENSAL records: (T''do, T''qo, X''d, Xl), Pai order G1..G10.
SUBTRANSIENT = {
    "G1": (0.03, 0.05, 0.1500, 0.1500), "G2": (0.03, 0.05, 0.1952, 0.1960),
    "G3": (0.03, 0.05, 0.2310, 0.2645), "G4": (0.03, 0.05, 0.2071, 0.2803),
    "G5": (0.03, 0.05, 0.3564, 0.2916), "G6": (0.03, 0.05, 0.1725, 0.1546),
    "G7": (0.03, 0.05, 0.1960, 0.2576), "G8": (0.03, 0.05, 0.1767, 0.1736),
    "G9": (0.03, 0.05, 0.2508, 0.2622), "G10": (0.03, 0.05, 0.1860, 0.1500),
}

IDE = {"pq": 1, "pv": 2, "slack": 3}
lines = []
w = lines.append
w(f"0, {case['base_mva']:.2f}, 33, 0, 1, {case['frequency_hz']:.2f}     / PSS(R)E-33 RAW, {case['name']}")
w(case["title"])
w("written by reference/ne39_to_psse.py from plant-sim/cases/ne39.toml")
for b in case["bus"]:
    w(f"{b['id']},'BUS{b['id']:<5}', {b['base_kv']:.4f},{IDE[b['kind']]},   1,   1,   1,1.00000,   0.0000,1.10000,0.90000,1.10000,0.90000")
w("0 / END OF BUS DATA, BEGIN LOAD DATA")
for l in case["load"]:
    w(f"{l['bus']},'1 ',1,   1,   1,{l['p_mw']:.4f},{l['q_mvar']:.4f},0.0,0.0,0.0,0.0,   1,1,0")
w("0 / END OF LOAD DATA, BEGIN FIXED SHUNT DATA")
for s in case.get("shunt", []):
    w(f"{s['bus']},'1 ',1,{s['g_mw']:.4f},{s['b_mvar']:.4f}")
w("0 / END OF FIXED SHUNT DATA, BEGIN GENERATOR DATA")
for g in case["generator"]:
    w(f"{g['bus']},'1 ',{g['p_mw']:.4f},0.0,9999.0,-9999.0,{g['vset_pu']:.5f},0,{g['mbase_mva']:.1f},"
      f"{g.get('ra_pu_m', 0.0):.6f},{g['x_dp_pu_m']:.6f},0.0,0.0,1.0,1,100.0,9999.0,-9999.0,1,1.0")
w("0 / END OF GENERATOR DATA, BEGIN BRANCH DATA")
xfmrs = []
for br in case["branch"]:
    if "tap" in br:
        xfmrs.append(br)
        continue
    w(f"{br['from']},{br['to']},'1 ',{br['r_pu']:.6f},{br['x_pu']:.6f},{br['b_pu']:.6f},0.0,0.0,0.0,0.0,0.0,0.0,0.0,1,1,0.0,1,1.0")
w("0 / END OF BRANCH DATA, BEGIN TRANSFORMER DATA")
for br in xfmrs:
    w(f"{br['from']},{br['to']},0,'1 ',1,1,1,0.0,0.0,2,'T{br['from']}-{br['to']}',1,1,1.0")
    w(f"{br['r_pu']:.6f},{br['x_pu']:.6f},{case['base_mva']:.2f}")
    w(f"{br['tap']:.5f},0.0,{br.get('shift_deg', 0.0):.3f},0.0,0.0,0.0,0,0,1.1,0.9,1.1,0.9,33,0,0.0,0.0,0.0")
    w("1.00000,0.0")
w("0 / END OF TRANSFORMER DATA, BEGIN AREA DATA")
for section in ["TWO-TERMINAL DC", "VSC DC LINE", "IMPEDANCE CORRECTION", "MULTI-TERMINAL DC",
                "MULTI-SECTION LINE", "ZONE", "INTER-AREA TRANSFER", "OWNER", "FACTS DEVICE",
                "SWITCHED SHUNT", "GNE DEVICE", "INDUCTION MACHINE"]:
    w(f"0 / END OF PREVIOUS DATA, BEGIN {section} DATA")
w("0 / END OF INDUCTION MACHINE DATA")
w("Q")
(out / "ne39.raw").write_text("\n".join(lines) + "\n")

cls = [f"{g['bus']} 'GENCLS' 1 {g['h_s']:.4f} {g.get('d_pu_m', 0.0):.4f} /" for g in case["generator"]]
(out / "ne39_gencls.dyr").write_text("\n".join(cls) + "\n")

rou = []
for g in case["generator"]:
    tdpp, tqpp, xdpp, xl = SUBTRANSIENT[g["name"]]
    if g["t_q0p_s"] == 0.0:
        rou.append(f"{g['bus']} 'GENSAL' 1 {g['t_d0p_s']:.4f} {tdpp:.4f} {tqpp:.4f} {g['h_s']:.4f} {g.get('d_pu_m', 0.0):.4f}\n"
                   f"   {g['x_d_pu_m']:.4f} {g['x_q_pu_m']:.4f} {g['x_dp_pu_m']:.4f} {xdpp:.4f} {xl:.4f} 0.0 0.0 /")
    else:
        rou.append(f"{g['bus']} 'GENROU' 1 {g['t_d0p_s']:.4f} {tdpp:.4f} {g['t_q0p_s']:.4f} {tqpp:.4f} {g['h_s']:.4f} {g.get('d_pu_m', 0.0):.4f}\n"
                   f"   {g['x_d_pu_m']:.4f} {g['x_q_pu_m']:.4f} {g['x_dp_pu_m']:.4f} {g['x_qp_pu_m']:.4f} {xdpp:.4f} {xl:.4f} 0.0 0.0 /")
(out / "ne39_genrou.dyr").write_text("\n".join(rou) + "\n")
print("wrote", out / "ne39.raw", out / "ne39_gencls.dyr", out / "ne39_genrou.dyr")
