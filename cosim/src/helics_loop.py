"""HELICS's 3-federate lockstep loop, for `cosim bench lockstep --helics`.

Three federates, each in its own process, over HELICS's `ipc` core
(shared-memory queues) by default: the plant's values go to the
emulator, the emulator's to the controller, the controller's back to the
plant. Values: 30, 30 and 10 doubles, as the NE-39 default's frames
carry about that much. Two shapes (--shape):

- strict: each step carries the values around the whole loop, as our
  lockstep does (the controllers' inputs of tick k use the plant's
  measurements of k): three hops ordered within the step by time offsets
  (plant at n, emulator at n + 1/4, controller at n + 1/2; the plant's
  step n + 1 sees the controller's values of n);
- pipelined: every federate steps at whole times and reads what its
  source published the step before: one hop per federate per step, a
  value takes three steps around the loop. This is the loop the earlier
  HELICS figures of docs/performance.md were measured with.

    python helics_loop.py --steps 5000 [--shape strict] [--core ipc]

prints one JSON line: steps per second of the plant's loop (from its
first step to its last, set-up excluded), the median and p99 step time,
and the plant's last value (each hop adds one: 3 * steps - 3 strict,
steps pipelined), which shows that every step carried it.
"""

import argparse
import json
import multiprocessing as mp
import os
import queue
import sys
import time

import helics as h

ROLES = {
    # name: (offset in steps, input from, output width)
    "plant": (0.0, "ctrl", 30),
    "emu": (0.25, "plant", 30),
    "ctrl": (0.5, "emu", 10),
}


def federate(role, steps, shape, core, broker, out):
    offset, source, width = ROLES[role]
    # Named after the broker (this run's own): the ipc core's shared-memory
    # queues carry the name, and main() removes them at the end.
    name = f"{broker}_{role}"
    fi = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreTypeFromString(fi, core)
    h.helicsFederateInfoSetCoreInitString(fi, f"--federates=1 --broker={broker}")
    if shape == "strict":
        h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_DELTA, 0.25)
    else:
        offset = 0.0
        h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_PERIOD, 1.0)
    # Granted exactly the time requested (no early grants on new values).
    h.helicsFederateInfoSetFlagOption(fi, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    fed = h.helicsCreateValueFederate(name, fi)
    pub = h.helicsFederateRegisterGlobalPublication(fed, f"{broker}/{role}/out", h.HELICS_DATA_TYPE_VECTOR, "")
    sub = h.helicsFederateRegisterSubscription(fed, f"{broker}/{source}/out", "")
    h.helicsInputSetDefaultVector(sub, [0.0])
    h.helicsFederateEnterExecutingMode(fed)
    values = [0.0] * width
    times = []
    start = None
    for n in range(steps):
        t0 = time.perf_counter()
        granted = h.helicsFederateRequestTime(fed, n + offset)
        if granted + 1e-9 < n + offset:
            raise SystemExit(f"{role}: granted {granted} before {n + offset}")
        # Each hop adds one: the plant's value after its last step shows
        # that every step carried the value around the whole loop.
        values[0] = h.helicsInputGetVector(sub)[0] + 1.0
        h.helicsPublicationPublishVector(pub, values)
        if start is None:
            start = t0
        else:
            times.append(time.perf_counter() - t0)
    wall = time.perf_counter() - start
    h.helicsFederateDisconnect(fed)
    h.helicsFederateFree(fed)
    if role == "plant":
        times.sort()
        out.put(
            {
                "steps_per_s": (steps - 1) / wall,
                "step_p50_us": times[len(times) // 2] * 1e6,
                "step_p99_us": times[int(len(times) * 0.99)] * 1e6,
                "steps": steps,
                "shape": shape,
                "core": core,
                "helics": h.helicsGetVersion(),
                "check": values[0],
            }
        )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--core", default="ipc")
    ap.add_argument("--shape", choices=["strict", "pipelined"], default="strict")
    a = ap.parse_args()
    if not 10 <= a.steps <= 10_000_000:
        raise SystemExit(f"--steps {a.steps}: use 10 to 10000000")
    name = f"cosimbench{mp.current_process().pid}"
    broker = h.helicsCreateBroker(a.core, name, f"--federates=3 --name={name}")
    out = mp.Queue()
    ps = [mp.Process(target=federate, args=(r, a.steps, a.shape, a.core, name, out)) for r in ROLES]
    try:
        for p in ps:
            p.start()
        result = None
        while result is None:
            try:
                result = out.get(timeout=0.5)
            except queue.Empty:
                # A federate that failed ends the loop at once, not at a timeout.
                failed = [p.exitcode for p in ps if p.exitcode not in (None, 0)]
                if failed:
                    raise SystemExit(f"a federate failed: exit codes {failed}")
                if all(p.exitcode == 0 for p in ps):
                    raise SystemExit("the plant federate ended without its figures")
        for p in ps:
            p.join(timeout=60)
        h.helicsBrokerWaitForDisconnect(broker, 10_000)
        h.helicsBrokerFree(broker)
        h.helicsCloseLibrary()
    finally:
        for p in ps:
            if p.is_alive():
                p.terminate()
        # The ipc core leaves its queues in /dev/shm ("<federate>_core_<id>"
        # and "..._state"): remove this run's, which carry its broker's
        # name, whether or not the loop succeeded.
        shm = "/dev/shm"
        if os.path.isdir(shm):
            for f in os.listdir(shm):
                if f.startswith(name + "_"):
                    try:
                        os.remove(os.path.join(shm, f))
                    except OSError:
                        pass
    bad = [p.exitcode for p in ps if p.exitcode != 0]
    if bad:
        raise SystemExit(f"a federate failed: exit codes {bad}")
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())
