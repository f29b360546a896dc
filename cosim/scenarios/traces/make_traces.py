#!/usr/bin/env python3
"""Makes the two example traces shipped beside this script (standard
library only, fixed seeds, so the files are reproducible byte for byte):

- wan-congested.csv: a one-way delay trace (time_s,delay_ms) in 10 ms
  steps over 20 s: 20 ms of propagation, a queueing delay that follows a
  mean-reverting random walk with two congestion episodes (4-7 s and
  12-14 s) where it climbs to about 150 ms, and losses in bursts (a
  Gilbert chain, more likely in the episodes). Synthetic, in the shape of
  a congested WAN path, not a capture.
- cell-uplink.mahimahi: a Mahimahi delivery-opportunity trace (one ms
  timestamp per 1504-byte opportunity) of 10 s whose capacity wanders
  between about 0.5 and 3 Mbit/s in 100 ms blocks, as a cellular uplink's
  does. Synthetic as well.

Run: python3 make_traces.py (writes both files next to itself).
"""
import os
import random

HERE = os.path.dirname(os.path.abspath(__file__))


def wan(path):
    rng = random.Random(2026)
    q = 5.0
    bad = False
    lines = ["# Synthetic congested-WAN delay trace (make_traces.py, seed 2026)", "time_s,delay_ms"]
    for i in range(2000):
        t = i * 0.01
        congested = 4.0 <= t < 7.0 or 12.0 <= t < 14.0
        target = 130.0 if congested else 5.0
        q += 0.05 * (target - q) + rng.gauss(0.0, 3.0)
        q = max(q, 0.0)
        bad = rng.random() < (0.3 if bad else (0.02 if congested else 0.002))
        lost = bad and rng.random() < 0.7
        lines.append(f"{t:.2f}," + ("lost" if lost else f"{20.0 + q:.3f}"))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def cell(path):
    rng = random.Random(7)
    mbps = 1.5
    out = []
    carry = 0.0
    for block in range(100):
        mbps = min(3.0, max(0.5, mbps + rng.gauss(0.0, 0.4)))
        per_ms = mbps * 1e6 / 8.0 / 1504.0 / 1000.0
        for ms in range(block * 100 + 1, block * 100 + 101):
            carry += per_ms
            while carry >= 1.0:
                out.append(ms)
                carry -= 1.0
    if out[-1] != 10000:
        out.append(10000)
    with open(path, "w") as f:
        f.write("\n".join(str(m) for m in out) + "\n")


if __name__ == "__main__":
    wan(os.path.join(HERE, "wan-congested.csv"))
    cell(os.path.join(HERE, "cell-uplink.mahimahi"))
