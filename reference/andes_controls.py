#!/usr/bin/env python3
"""Reference trajectories of NE-39 with PSS/E GENROU machines, IEEET1
exciters and TGOV1 governors from ANDES (an independent simulator), for
plant-sim's GENROU and controls tests.

Pinned: andes==2.0.0 (PyPI). Not run by CI; CI compares against the CSV
this writes (reference/README.md).

    python3 -m venv /tmp/andes-venv && /tmp/andes-venv/bin/pip install andes==2.0.0
    /tmp/andes-venv/bin/python reference/andes_controls.py

Writes plant-sim/tests/data/ne39_{controls,pss,esdc2a,gast,st2cut,static,ac}.dyr (the cases,
also read by the Rust tests) and plant-sim/tests/data/andes_ne39_*.csv
(`andes_controls.py controls`, `pss`, `esdc1a`, `esdc2a`, `gast` or
`st2cut`, `static` or `ac` for one of them; `ac` has EXAC1, ESAC1A and
ESST4B; `static` has EXST1, ESST1A,
ESST3A, IEEEG1 and HYGOV (see below); `gast` puts GAST governors on four machines,
`st2cut` an ST2CUT stabilizer with two speed inputs on G2..G9; esdc1a and esdc2a replace the IEEET1 by ESDC1A / ESDC2A with a lag-lead
TC = 1 s, TB = 10 s).

The case: plant-sim/tests/data/ne39.raw; G1..G9 GENROU as in
ne39_genrou.dyr but with saturation S(1.0) = 0.05, S(1.2) = 0.3 (ANDES
replaces S(1.2) = 0 by 1, so zero saturation cannot be compared); G10
GENCLS (ANDES has no GENSAL); IEEET1 on G2..G9 with NE-39's DC1 data
(plant_sim::controls::ne39_ieeet1) and TR = 0.02 s; TGOV1 on all ten
with plant_sim::controls::NE39_TGOV1. Table II fault 1 (bus 17, 0 + j1e-4
pu, 0.5 s to 0.6 s, line 17-18 tripped at 0.6 s), 10 s.
Integration as reference/andes_ne39.py (trapezoid, fixed step, honest
Newton, events re-stored with eps = 1e-7), at 0.1 ms (about 9 min).
Output: t_s, delta_rad_G1..G10, omega_pu_G1..G10 every 10 ms.
"""
import pathlib
import re

import andes
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "plant-sim/tests/data"
GEN_BUS = [39, 31, 32, 33, 34, 35, 36, 37, 38, 30]
T_END, SAMPLE, TSTEP = 10.0, 0.01, 1e-4
# bus: KA, TA, VRMAX, VRMIN, KE, TE, E1, SE1, E2, SE2, KF, TF (controls.rs ne39_ieeet1)
IEEET1 = {
    31: (6.2, 0.05, 5.0, -5.0, 0.63, 0.41, 3.0, 0.66, 4.0, 0.88, 0.06, 0.5),
    32: (5.0, 0.06, 5.0, -5.0, -0.02, 0.5, 3.0, 0.13, 4.0, 0.34, 0.08, 1.0),
    33: (5.0, 0.06, 5.0, -5.0, -0.05, 0.5, 3.0, 0.08, 4.0, 0.31, 0.08, 1.0),
    34: (40.0, 0.02, 10.0, -10.0, -0.04, 0.785, 3.0, 0.03, 4.0, 0.91, 0.03, 1.0),
    35: (5.0, 0.02, 5.0, -5.0, 1.0, 0.471, 3.0, 0.08, 4.0, 0.25, 0.08, 1.25),
    36: (40.0, 0.02, 6.5, -6.5, 1.0, 0.73, 3.0, 0.03, 4.0, 0.74, 0.03, 1.0),
    37: (5.0, 0.02, 5.0, -5.0, -0.05, 0.528, 3.0, 0.09, 4.0, 0.28, 0.09, 1.26),
    38: (40.0, 0.02, 10.5, -10.5, 1.0, 1.4, 3.0, 0.03, 4.0, 0.85, 0.03, 1.0),
}
TGOV1 = (0.05, 0.5, 1.5, 0.0, 1.0, 5.0, 0.0)  # R, T1, VMAX, VMIN, T2, T3, Dt (NE39_TGOV1)
# Second case ("pss"): G6..G9 SEXS instead of IEEET1 (TA/TB, TB, K, TE, EMIN, EMAX),
# and an IEEEST on G2..G9 with the lead-lags of Hiskens' NE-39 PSS data
# (datane_hiskens.m pss_con: KS = (k Tw)/Tw, T5 = T6 = Tw = 10 s), inputs:
# speed (MODE 1) on all eight. MODES 3 (electrical power) and 5 (terminal
# voltage), tried on G8 and G9 with KS = -0.2, stop ANDES 2.0.0 at the
# fault ("Time step reduced to zero" at t = 0.5 s, with or without step
# shrinking) while our run of the same case goes through; they are checked
# by step tests only. MODE 4 differs by definition (ANDES: Pm - Pm0).
SEXS = (0.1, 10.0, 100.0, 0.05, 0.0, 6.0)
PSS = {  # bus: MODE, KS, T1, T2, T3, T4
    31: (1, 0.5, 5.0, 0.4, 1.0, 0.1), 32: (1, 0.5, 3.0, 0.2, 2.0, 0.2),
    33: (1, 2.0, 1.0, 0.1, 1.0, 0.3), 34: (1, 1.0, 1.5, 0.2, 1.0, 0.1),
    35: (1, 4.0, 0.5, 0.1, 0.5, 0.05), 36: (1, 7.5, 0.2, 0.02, 0.5, 0.1),
    37: (1, 2.0, 1.0, 0.2, 1.0, 0.1), 38: (1, 2.0, 1.0, 0.5, 2.0, 0.1),
}

# Fourth case ("gast"): GAST instead of TGOV1 on four machines (G10, G3,
# G4, G7: initial outputs 0.21, 0.75, 0.67, 0.70 pu on their machine
# bases), typical values (R, T1, T2, T3, KT, VMAX, VMIN, DTURB), and an
# ambient temperature limit AT 0.01-0.015 pu above each initial output, so
# that the temperature limit AT + KT (AT - x3) is reached after the fault
# and the low-value gate acts.
GAST_AT = {30: 0.22, 32: 0.76, 33: 0.68, 36: 0.71}
GAST = "0.05 0.4 0.1 3.0 {at} 2.0 1.0 -0.05 0.0"


# Fifth case ("static"): static and compound-source exciters and the
# IEEEG1 and HYGOV governors. EXST1 on G2, G3; ESST1A on G4, G5; ESST3A on
# G6, G7; IEEET1 stays on G8, G9. IEEEG1 on G1..G5 (high-pressure fractions
# only, summing to 1, as ANDES normalises them and gives the low-pressure
# output to a second machine), HYGOV on G6, G7, TGOV1 on G8..G10. Chosen
# where the two programs' definitions coincide (reference/README.md):
# HYGOV with r Tr = 1 (ANDES's PI integrates e without 1/(r Tr)) and a
# velocity limit that does not bind (ANDES puts it on the PI's integral,
# PSS/E on the gate servo); EXST1 with limits that do not bind (ANDES takes
# VRMAX - KC Ifd without the factor Vt). ESST1A's DYR fields are written for
# ANDES in the order its reader expects (TB before TC, KA after VAMIN, ...),
# which is not PSS/E's; the case file keeps PSS/E's order.
EXST1 = "0.02 0.2 -0.2 1.0 10.0 80.0 0.05 8.0 -6.0 0.05 0.02 1.0"  # TR VIMAX VIMIN TC TB KA TA VRMAX VRMIN KC KF TF
ESST1A = dict(UEL=1, VOS=1, TR=0.02, VIMAX=0.3, VIMIN=-0.3, TC=1.0, TB=8.0, TC1=0.0, TB1=0.0, KA=100.0, TA=0.04,
              VAMAX=8.0, VAMIN=-6.0, VRMAX=7.0, VRMIN=-5.0, KC=0.04, KF=0.01, TF=1.0, KLR=2.0, ILR=4.0)
ESST1A_PSSE = ["UEL", "VOS", "TR", "VIMAX", "VIMIN", "TC", "TB", "TC1", "TB1", "KA", "TA", "VAMAX", "VAMIN",
               "VRMAX", "VRMIN", "KC", "KF", "TF", "KLR", "ILR"]
ESST1A_ANDES = ["UEL", "VOS", "TR", "VIMAX", "VIMIN", "TB", "TC", "TB1", "TC1", "VAMAX", "VAMIN", "KA", "TA",
                "ILR", "KLR", "VRMAX", "VRMIN", "KF", "TF", "KC"]
# TR VIMAX VIMIN KM TC TB KA TA VRMAX VRMIN KG KP KI VBMAX KC XL VGMAX THETAP TM VMMAX VMMIN
ESST3A = "0.02 0.2 -0.2 8.0 1.0 5.0 20.0 0.02 10.0 -10.0 1.0 6.0 0.0 8.0 0.2 0.08 6.0 10.0 0.4 1.0 0.0"
# JBUS M K T1 T2 T3 UO UC PMAX PMIN T4 K1 K2 T5 K3 K4 T6 K5 K6 T7 K7 K8
IEEEG1 = "0 0 20.0 0.2 0.05 0.1 0.5 -0.5 1.5 0.0 0.3 0.3 0.0 7.0 0.4 0.0 0.6 0.3 0.0 0.05 0.0 0.0"
HYGOV = "0.05 0.5 2.0 0.05 0.5 10.0 1.5 0.0 1.0 1.2 0.5 0.08"  # R r Tr Tf Tg VELM GMAX GMIN TW At Dturb qNL


# Sixth case ("ac"): AC rotating and PI-regulated static exciters. EXAC1 on
# G2, G3; ESAC1A on G4, G5; ESST4B on G6, G7; IEEET1 stays on G8, G9.
# Chosen where the two programs' definitions coincide (reference/README.md):
# TR = 0 for EXAC1 (ANDES's EXAC1 takes the bus voltage, not its TR lag);
# ESAC1A without rate feedback (KF = 0: ANDES's ESAC1A computes VF but does
# not feed it back) and with VR limits that do not bind (ANDES has none),
# its transient gain reduced by a lead-lag instead; ESST4B with KIM > 0 and
# KG > 0 (with KIM = 0 ANDES keeps the initial VM in the zero-gain
# integrator, where PSS/E's reading carries it through VR). ESAC1A's DYR
# fields are written for ANDES in the order its reader expects.
EXAC1 = "0.0 0.0 0.0 400.0 0.02 8.0 -5.0 0.8 0.03 1.0 0.2 0.38 1.0 3.14 0.03 4.18 0.1"  # TR TB TC KA TA VRMAX VRMIN TE KF TF KC KD KE E1 SE1 E2 SE2
ESAC1A = dict(TR=0.02, TB=10.0, TC=1.0, KA=200.0, TA=0.02, VAMAX=8.0, VAMIN=-5.0, TE=0.8, KF=0.0, TF=1.0, KC=0.2,
              KD=0.38, KE=1.0, E1=3.14, SE1=0.03, E2=4.18, SE2=0.1, VRMAX=50.0, VRMIN=-50.0)
ESAC1A_PSSE = ["TR", "TB", "TC", "KA", "TA", "VAMAX", "VAMIN", "TE", "KF", "TF", "KC", "KD", "KE", "E1", "SE1", "E2",
               "SE2", "VRMAX", "VRMIN"]
ESAC1A_ANDES = ["TR", "TB", "TC", "VAMAX", "VAMIN", "KA", "TA", "VRMAX", "VRMIN", "TE", "E1", "SE1", "E2", "SE2", "KC",
                "KD", "KE", "KF", "TF"]
# TR KPR KIR VRMAX VRMIN TA KPM KIM VMMAX VMMIN KG KP KI VBMAX KC XL THETAP
# VBMAX = 20 is above VB here: where it binds at the start, ANDES 2.0.0
# initialises its inner PI with the limited VB but its VB output unlimited
# ("vout ESST4B 5 | 0.457 | ue * VB_y * PI2_y - vout": initialisation fails).
ESST4B = "0.02 10.75 10.75 6.0 -4.0 0.02 1.0 5.0 99.0 -99.0 1.0 9.3 0.0 20.0 0.113 0.124 0.0"


# Seventh case ("acwide"): "ac" with limits that do not bind (EXAC1's VR,
# ESAC1A's VA and ESST4B's VR at +-50, +-40, +-50 pu), at 1 ms for 5 s: the
# AC exciters and ESST4B where the two programs' limit handling cannot differ.
WIDE = {"EXAC1": ("8.0 -5.0", "50.0 -50.0"), "ESAC1A": ("8.0 -5.0", "40.0 -40.0"), "ESST4B": ("6.0 -4.0", "50.0 -50.0")}


def write_dyr(case="controls", order=None):
    src = (DATA / "ne39_genrou.dyr").read_text()
    records = re.findall(r"[^/]*/", src)
    out = []
    for rec in records:
        rec = rec.strip()
        if "'GENSAL'" in rec:
            # G10: GENCLS with its H (field 7 of GENSAL: BUS MODEL ID T'do T''do T''qo H ...).
            f = rec.replace("/", "").split()
            out.append(f"{f[0]} 'GENCLS' {f[2]} {f[6]} 0.0 /")
        else:
            out.append(re.sub(r"0\.0 0\.0 /$", "0.05 0.3 /", rec))
    for bus, (ka, ta, vrmax, vrmin, ke, te, e1, se1, e2, se2, kf, tf) in IEEET1.items():
        if case in ("esdc1a", "esdc2a"):
            # ESDC1A / ESDC2A: the same DC1 data with a lag-lead TC = 1 s, TB = 10 s, TR = 0.
            # ESDC1A is not usable as a reference with ANDES 2.0.0: its initial
            # limit check crashes (an IndexError in Limiter._show_adjust), and with
            # allow_adjust = 0 the case loses synchronism after the fault (also with
            # one VRMAX/VRMIN for every unit) while ours stays stable. Not traced.
            out.append(f"{bus} '{case.upper()}' 1 0 {ka} {ta} 10.0 1.0 {vrmax} {vrmin} {ke} {te} {kf} {tf} 0 {e1} {se1} {e2} {se2} /")
        elif case == "static" and bus in (31, 32):
            out.append(f"{bus} 'EXST1' 1 {EXST1} /")
        elif case == "static" and bus in (33, 34):
            names = order or ESST1A_PSSE
            out.append(f"{bus} 'ESST1A' 1 " + " ".join(str(ESST1A[n]) for n in names) + " /")
        elif case == "static" and bus in (35, 36):
            out.append(f"{bus} 'ESST3A' 1 {ESST3A} /")
        elif case in ("ac", "acwide") and bus in (31, 32):
            data = EXAC1.replace(*WIDE["EXAC1"], 1) if case == "acwide" else EXAC1
            out.append(f"{bus} 'EXAC1' 1 {data} /")
        elif case in ("ac", "acwide") and bus in (33, 34):
            names = order or ESAC1A_PSSE
            data = dict(ESAC1A, VAMAX=40.0, VAMIN=-40.0) if case == "acwide" else ESAC1A
            out.append(f"{bus} 'ESAC1A' 1 " + " ".join(str(data[n]) for n in names) + " /")
        elif case in ("ac", "acwide") and bus in (35, 36):
            data = ESST4B.replace(*WIDE["ESST4B"], 1) if case == "acwide" else ESST4B
            out.append(f"{bus} 'ESST4B' 1 {data} /")
        elif case == "pss" and bus >= 35:
            out.append(f"{bus} 'SEXS' 1 " + " ".join(str(v) for v in SEXS) + " /")
        else:
            out.append(f"{bus} 'IEEET1' 1 0.02 {ka} {ta} {vrmax} {vrmin} {ke} {te} {kf} {tf} 0 {e1} {se1} {e2} {se2} /")
    for bus in GEN_BUS:
        if case == "static" and bus in (39, 31, 32, 33, 34):
            out.append(f"{bus} 'IEEEG1' 1 {IEEEG1} /")
        elif case == "static" and bus in (35, 36):
            out.append(f"{bus} 'HYGOV' 1 {HYGOV} /")
        elif case == "gast" and bus in GAST_AT:
            out.append(f"{bus} 'GAST' 1 " + GAST.format(at=GAST_AT[bus]) + " /")
        else:
            out.append(f"{bus} 'TGOV1' 1 " + " ".join(str(v) for v in TGOV1) + " /")
    if case == "st2cut":
        # ST2CUT on G2..G9: both inputs speed (K2 = KS / 2 through a slower
        # transducer), washout 10 s, the PSS lead-lags as T5..T8, T9 = T10 = 0.
        for bus, (mode, ks, t1, t2, t3, t4) in PSS.items():
            out.append(f"{bus} 'ST2CUT' 1 1 0 1 0 {ks} {ks / 2} 0.02 0.05 10.0 10.0 {t1} {t2} {t3} {t4} 0 0 0.2 -0.2 0 0 /")
    if case == "pss":
        for bus, (mode, ks, t1, t2, t3, t4) in PSS.items():
            out.append(f"{bus} 'IEEEST' 1 {mode} 0 0 0 0 0 0 0 {t1} {t2} {t3} {t4} 10.0 10.0 {ks} 0.2 -0.2 0 0 /")
    path = DATA / f"ne39_{case}.dyr"
    if order is not None:
        # A variant for ANDES's reader, not a fixture.
        path = pathlib.Path("/tmp") / f"ne39_{case}_andes.dyr"
    path.write_text("\n".join(out) + "\n")
    print("wrote", path)
    return path


def run(dyr, case="controls"):
    ss = andes.load(
        str(DATA / "ne39.raw"), addfile=str(dyr), setup=False, no_output=True, default_config=True,
        config_option=["PQ.pq2z=0", "PQ.p2p=0", "PQ.p2i=0", "PQ.p2z=1", "PQ.q2q=0", "PQ.q2i=0", "PQ.q2z=1",
                       "PFlow.tol=1e-10", "TDS.method=trapezoid", f"TDS.tstep={TSTEP}", "TDS.fixt=1",
                       "TDS.shrinkt=0", "TDS.tol=1e-8", "TDS.honest=1", "TDS.criteria=0",
                       # ANDES 2.0.0 crashes reporting an initial limit adjustment of ESDC1A/2A
                       # (an IndexError in Limiter._show_adjust); no adjustment is needed here.
                       "ESDC1A.allow_adjust=0", "ESDC2A.allow_adjust=0"])
    ss.add("Fault", {"bus": 17, "tf": 0.5, "tc": 0.6, "rf": 0.0, "xf": 1e-4})
    lines = [i for i, b1, b2 in zip(ss.Line.idx.v, ss.Line.bus1.v, ss.Line.bus2.v) if {b1, b2} == {17, 18}]
    assert len(lines) == 1, lines
    ss.add("Toggle", {"model": "Line", "dev": lines[0], "t": 0.6})
    ss.setup()
    if case in ("esdc1a", "esdc2a"):
        assert ss.GENROU.n == 9 and getattr(ss, case.upper()).n == 8 and ss.TGOV1.n == 10
    elif case == "st2cut":
        assert ss.GENROU.n == 9 and ss.IEEET1.n == 8 and ss.TGOV1.n == 10 and ss.ST2CUT.n == 8
    elif case == "static":
        assert (ss.GENROU.n, ss.EXST1.n, ss.ESST1A.n, ss.ESST3A.n, ss.IEEET1.n) == (9, 2, 2, 2, 2)
        assert (ss.IEEEG1.n, ss.HYGOV.n, ss.TGOV1.n) == (5, 2, 3)
    elif case in ("ac", "acwide"):
        assert (ss.GENROU.n, ss.EXAC1.n, ss.ESAC1A.n, ss.ESST4B.n, ss.IEEET1.n, ss.TGOV1.n) == (9, 2, 2, 2, 2, 10)
    elif case == "gast":
        assert ss.GENROU.n == 9 and ss.IEEET1.n == 8 and ss.TGOV1.n == 6 and ss.GAST.n == 4
    elif case == "pss":
        assert ss.GENROU.n == 9 and ss.IEEET1.n == 4 and ss.SEXS.n == 4 and ss.IEEEST.n == 8 and ss.TGOV1.n == 10
    else:
        assert ss.GENROU.n == 9 and ss.GENCLS.n == 1 and ss.IEEET1.n == 8 and ss.TGOV1.n == 10
    ss.PFlow.run()
    assert ss.PFlow.converged
    ss.TDS.config.tf = T_END
    ss.TDS.init()
    ss.switch_dict.clear()
    ss.store_switch_times(ss.exist.pflow_tds, eps=1e-7)
    ss.TDS.run()
    t = np.array(ss.dae.ts.t)
    cols_d, cols_w = [], []
    for b in GEN_BUS:
        for model in (ss.GENROU, ss.GENCLS):
            buses = list(model.bus.v)
            if b in buses:
                k = buses.index(b)
                cols_d.append(ss.dae.ts.x[:, model.delta.a[k]])
                cols_w.append(ss.dae.ts.x[:, model.omega.a[k]])
    grid = np.round(np.arange(SAMPLE, T_END + SAMPLE / 2, SAMPLE), 9)
    out = DATA / f"andes_ne39_{case}.csv"
    with out.open("w") as fh:
        fh.write("t_s," + ",".join(f"delta_rad_G{k + 1}" for k in range(10)) + ","
                 + ",".join(f"omega_pu_G{k + 1}" for k in range(10)) + "\n")
        vals = [np.interp(grid, t, c) for c in cols_d + cols_w]
        for i, tg in enumerate(grid):
            fh.write(f"{tg:.3f}," + ",".join(f"{v[i]:.10f}" for v in vals) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    import sys
    for case in sys.argv[1:] or ["controls", "pss", "esdc2a"]:
        path = write_dyr(case)
        if case == "static":
            path = write_dyr(case, order=ESST1A_ANDES)
        if case in ("ac", "acwide"):
            path = write_dyr(case, order=ESAC1A_ANDES)
        if case == "acwide":
            TSTEP, T_END = 1e-3, 5.0
        run(path, case)
