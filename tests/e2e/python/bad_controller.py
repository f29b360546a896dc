#!/usr/bin/env python3
"""A broken external controller, for the tests: joins as area N with the
SDK's frames layer and at tick 0 sends one bad inputs frame (or nothing).

    bad_controller.py MODE --run RUN --info INFO.json
MODE: digest (another scenario's digest), nan (a NaN input), generator
(a generator outside the area), count (the header's record count wrong),
silent (connects, then sends nothing)."""
import argparse
import ctypes
import time

import cosim_sdk as sdk

ap = argparse.ArgumentParser()
ap.add_argument("mode", choices=["digest", "nan", "generator", "count", "silent"])
ap.add_argument("--run", required=True)
ap.add_argument("--info", required=True)
args = ap.parse_args()
info = sdk.load_info(args.info)
ses = sdk.Session(args.run, info, timeout_s=30.0)
agents = [g["index"] for g in info["generators"]]
try:
    ses.records(ses.deliveries, 0, sdk.PHASE_DELIVER_B, sdk.SENDER_EMULATOR)
    ses.records(ses.measurements, 0, sdk.PHASE_PLANT_OUT, sdk.SENDER_PLANT)
    if args.mode == "silent":
        time.sleep(60)
    u = float("nan") if args.mode == "nan" else 0.0
    recs = [sdk.Record(sdk.NO_LINK, sdk.KIND_INPUT, 0, g, 0, (ctypes.c_double * 4)(u, 0, 0, 0)) for g in agents]
    if args.mode == "generator":
        recs[0].generator = 999
    ses.send(ses.inputs, 0, sdk.PHASE_INPUTS, recs,
             digest=info["digest"] ^ 1 if args.mode == "digest" else None,
             n_records=len(recs) + 1 if args.mode == "count" else None)
    time.sleep(60)  # the run must stop it
finally:
    ses.close()
