#!/usr/bin/env python3
"""An external area controller for `cosim run --external-controller N`,
written against the documented protocol (docs/protocol.md) with the
iceoryx2 package from PyPI (pip install iceoryx2==0.10.0) and ctypes
structures matching the Rust ABI (shared-types, pinned by its tests).

It runs the decentralized PFL law of eq. (26), u_i = -alpha_i (omega_i - 1),
for the generators of its area, from their local measurements; it is the
same law, with the same arithmetic, as the Rust controller, so a lockstep
run gives identical results (a test checks it).

    cosim external-info --area 2 SCENARIO.toml > info.json
    cosim run SCENARIO.toml --external-controller 2 --run-id demo &
    python3 decentralized_controller.py --run demo --info info.json
"""
import argparse
import ctypes
import json
import sys
import time

import iceoryx2 as iox2

MAX_RECORDS = 1024
KIND_LOCAL, KIND_INPUT = 5, 6
PHASE_DELIVER_B, PHASE_INPUTS, PHASE_STOP = 4, 5, 7


class Record(ctypes.Structure):
    """cosim.Record.v1, 56 bytes."""
    _fields_ = [
        ("link", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("sample_tick", ctypes.c_uint64),
        ("generator", ctypes.c_uint32),
        ("version", ctypes.c_uint32),
        ("f", ctypes.c_double * 4),
    ]

    @staticmethod
    def type_name() -> str:
        return "cosim.Record.v1"


class FrameHeader(ctypes.Structure):
    """cosim.FrameHeader.v1, 32 bytes."""
    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("phase", ctypes.c_uint32),
        ("sender", ctypes.c_uint32),
        ("digest", ctypes.c_uint64),
        ("n_records", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "cosim.FrameHeader.v1"


assert ctypes.sizeof(Record) == 56 and ctypes.sizeof(FrameHeader) == 32


def open_services(node, name):
    svc = (node.service_builder(iox2.ServiceName.new(name))
           .publish_subscribe(iox2.Slice[Record])
           .user_header(FrameHeader)
           .enable_safe_overflow(False)
           .subscriber_max_buffer_size(4)
           .subscriber_max_borrowed_samples(2)
           .history_size(0)
           .max_publishers(1)
           .max_subscribers(2)
           .max_nodes(4)
           .open_or_create())
    ev = (node.service_builder(iox2.ServiceName.new(name)).event()
          .max_listeners(2).max_notifiers(2).max_nodes(4).open_or_create())
    return svc, ev


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", required=True)
    ap.add_argument("--info", required=True, help="output of `cosim external-info`")
    ap.add_argument("--timeout-s", type=float, default=10.0)
    args = ap.parse_args()
    info = json.load(open(args.info))
    if info["control"] != "decentralized" or info["hosts_centre"]:
        sys.exit("this example runs the decentralized law only")
    gens = [(g["index"], g["alpha_pu"]) for g in info["generators"]]
    digest, sender, ticks, activate = info["digest"], info["sender"], info["ticks"], info["activate_tick"]

    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(f"cosim_{args.run}_")
    node = iox2.NodeBuilder.new().name(iox2.NodeName.new(f"py-controller-{info['area']}")).config(cfg).create(iox2.ServiceType.Ipc)
    rx_name = info["services"]["receive"].replace("<run>", args.run)
    tx_name = info["services"]["send"].replace("<run>", args.run)
    rx_svc, rx_ev = open_services(node, rx_name)
    tx_svc, tx_ev = open_services(node, tx_name)
    sub = rx_svc.subscriber_builder().buffer_size(4).create()
    listener = rx_ev.listener_builder().create()
    pub = (tx_svc.publisher_builder().initial_max_slice_len(MAX_RECORDS)
           .allocation_strategy(iox2.AllocationStrategy.Static).max_loaned_samples(2).create())
    notifier = tx_ev.notifier_builder().create()

    omega = {g: 1.0 for g, _ in gens}
    try:
        for k in range(ticks):
            # Receive phase 4 of tick k (a wake-up may be spurious: loop).
            start = time.monotonic()
            while True:
                sample = sub.receive()
                if sample is not None:
                    break
                if time.monotonic() - start > args.timeout_s:
                    sys.exit(f"no frame from the emulator for tick {k}")
                listener.timed_wait(iox2.Duration.from_millis(100))
            h = sample.user_header().contents
            if h.phase == PHASE_STOP:
                sys.exit(f"the emulator stopped the run at tick {h.tick}")
            if h.tick != k or h.phase != PHASE_DELIVER_B or h.digest != digest:
                sys.exit(f"unexpected frame tick {h.tick} phase {h.phase} at tick {k}")
            recs = sample.payload()
            for i in range(recs.len()):
                r = recs[i]
                if r.kind == KIND_LOCAL:
                    omega[r.generator] = r.f[0]
            del sample
            # Eq. (26), zero before activation, as the Rust controller.
            out = pub.loan_slice_uninit(len(gens))
            hdr = out.user_header().contents
            hdr.tick, hdr.phase, hdr.sender, hdr.digest, hdr.n_records, hdr._pad = k, PHASE_INPUTS, sender, digest, len(gens), 0
            payload = out.payload()
            for i, (g, alpha) in enumerate(gens):
                u = 0.0 if k < activate else -alpha * (omega[g] - 1.0)
                payload[i] = Record(0xFFFFFFFF, KIND_INPUT, k, g, 0, (ctypes.c_double * 4)(u, 0.0, 0.0, 0.0))
            out.assume_init().send()
            notifier.notify()
    finally:
        # Release the ports, or the node is left behind as dead (iceoryx2 notes).
        for port in (pub, sub):
            port.delete()
        del notifier, listener, pub, sub, rx_svc, tx_svc, rx_ev, tx_ev, node


if __name__ == "__main__":
    main()
