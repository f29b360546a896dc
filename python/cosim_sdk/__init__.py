"""cosim_sdk: an area controller for a cosim multi-process run, in Python.

Subclass `Controller` (the same set-up and per-tick methods as the Rust
trait `controllers::agent::AreaController`) and call `join(run, info,
controller)`: the package opens the area's services as every participant
does, checks the protocol version and the scenario digest on every frame,
and drives your controller in protocol order (docs/protocol.md). Set-up
comes from `cosim external-info --area N SCENARIO` (JSON).

    import cosim_sdk

    class Mine(cosim_sdk.Controller):
        def inputs(self, tick, local, u):
            for g in self.agents:
                u[g] = 0.0 if tick < self.info["activate_tick"] else -self.alpha[g] * (local[g][0] - 1.0)

    cosim_sdk.join("demo", cosim_sdk.load_info("info.json"), Mine)
"""
import ctypes
import json
import time

import iceoryx2 as iox2

PROTOCOL = 2
KIND_MEASUREMENT, KIND_COMMAND, KIND_STATUS, KIND_REFERENCE, KIND_LOCAL, KIND_INPUT = 1, 2, 3, 4, 5, 6
PHASE_PLANT_OUT, PHASE_DELIVER_A, PHASE_COMMANDS, PHASE_DELIVER_B, PHASE_INPUTS, PHASE_STOP, PHASE_REFERENCES = (
    1, 2, 3, 4, 5, 7, 8)
SENDER_PLANT, SENDER_EMULATOR = 0, 1
NO_LINK = 0xFFFFFFFF


class Record(ctypes.Structure):
    """cosim.Record.v1, 56 bytes (shared-types/include/cosim_wire.h)."""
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


class RunError(Exception):
    """The run stopped, a peer was silent, or a frame was refused."""


class Controller:
    """One area's controller. `info` is `cosim external-info`'s JSON;
    `self.agents` the generator indices of the area, `self.alpha[g]` the
    paper's gains, `self.links[l]` each link's route."""

    def __init__(self, info):
        self.info = info
        self.agents = [g["index"] for g in info["generators"]]
        self.alpha = {g["index"]: g["alpha_pu"] for g in info["generators"]}
        self.links = {l["index"]: l for l in info["links"]}

    def receive(self, link, record):
        """One delivered record (a MEASUREMENT, COMMAND, STATUS or REFERENCE)."""

    def inputs(self, tick, local, u):
        """Write u[g] for every agent g; local[g] = (omega_pu, pe_pu), no delay."""
        raise NotImplementedError

    def references(self, tick):
        """(link, sample_tick, value) records to send on links after the inputs."""
        return []


def load_info(path):
    with open(path) as f:
        info = json.load(f)
    if info.get("protocol") != PROTOCOL:
        raise RunError(f"{path}: protocol {info.get('protocol')}, this package speaks {PROTOCOL}")
    return info


def _open(node, svc, buffer):
    name = iox2.ServiceName.new(svc["name"])
    ps = (node.service_builder(name).publish_subscribe(iox2.Slice[Record]).user_header(FrameHeader)
          .enable_safe_overflow(False).subscriber_max_buffer_size(buffer).subscriber_max_borrowed_samples(2)
          .history_size(0).max_publishers(svc["max_publishers"]).max_subscribers(svc["max_subscribers"])
          .max_nodes(svc["max_nodes"]).open_or_create())
    ev = (node.service_builder(name).event().max_listeners(svc["max_subscribers"])
          .max_notifiers(svc["max_publishers"]).max_nodes(svc["max_nodes"]).open_or_create())
    return ps, ev


def join(run, info, controller_class, timeout_s=10.0):
    """Join run `run` as the controller of area info['area']; returns the
    per-tick compute times (s) of the controller."""
    if info["hosts_centre"]:
        raise RunError("the central controller needs the plant's network model: run it in Rust")
    ctrl = controller_class(info)
    services = {k: dict(v) for k, v in info["services"].items() if isinstance(v, dict)}
    for v in services.values():
        v["name"] = v["name"].replace("<run>", run)
    buffer, max_records = info["services"]["subscriber_buffer"], info["services"]["max_records"]
    digest, me, ticks, activate = info["digest"], info["sender"], info["ticks"], info["activate_tick"]
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(f"cosim_{run}_")
    node = iox2.NodeBuilder.new().name(iox2.NodeName.new(f"py-controller-{info['area']}")).config(cfg).create(
        iox2.ServiceType.Ipc)
    d_svc, d_ev = _open(node, services["deliveries"], buffer)
    m_svc, m_ev = _open(node, services["measurements"], buffer)
    u_svc, u_ev = _open(node, services["inputs"], buffer)
    ports = []
    d_sub = d_svc.subscriber_builder().buffer_size(buffer).create()
    m_sub = m_svc.subscriber_builder().buffer_size(buffer).create()
    d_lis, m_lis = d_ev.listener_builder().create(), m_ev.listener_builder().create()
    u_pub = (u_svc.publisher_builder().initial_max_slice_len(max_records)
             .allocation_strategy(iox2.AllocationStrategy.Static).max_loaned_samples(2).create())
    u_not = u_ev.notifier_builder().create()
    ports += [d_sub, m_sub, u_pub]
    l_pub = l_not = None
    if services["links"]["needed"]:
        l_svc, l_ev = _open(node, services["links"], buffer)
        l_pub = (l_svc.publisher_builder().initial_max_slice_len(max_records)
                 .allocation_strategy(iox2.AllocationStrategy.Static).max_loaned_samples(2).create())
        l_not = l_ev.notifier_builder().create()
        ports.append(l_pub)

    def receive(sub, lis, k, phase, sender):
        start = time.monotonic()
        while True:
            sample = sub.receive()
            if sample is not None:
                break
            if time.monotonic() - start > timeout_s:
                raise RunError(f"no frame (phase {phase}) for tick {k} within {timeout_s} s")
            lis.timed_wait(iox2.Duration.from_millis(100))
        h = sample.user_header().contents
        if h.phase == PHASE_STOP:
            raise RunError(f"the run was stopped at tick {h.tick}")
        if h.tick != k or h.phase != phase or h.sender != sender:
            raise RunError(f"frame tick {h.tick} phase {h.phase} sender {h.sender} refused at tick {k}")
        if h.digest != digest:
            raise RunError(f"the run has another scenario (digest {h.digest:016x}, mine {digest:016x})")
        return sample

    def send(pub, notifier, k, phase, recs):
        out = pub.loan_slice_uninit(len(recs))
        hdr = out.user_header().contents
        hdr.tick, hdr.phase, hdr.sender, hdr.digest, hdr.n_records, hdr._pad = k, phase, me, digest, len(recs), 0
        payload = out.payload()
        for i, r in enumerate(recs):
            payload[i] = r
        out.assume_init().send()
        notifier.notify()

    local = {g: (1.0, 0.0) for g in ctrl.agents}
    u = {g: 0.0 for g in ctrl.agents}
    compute_s = []
    try:
        for k in range(ticks):
            sample = receive(d_sub, d_lis, k, PHASE_DELIVER_B, SENDER_EMULATOR)
            recs = sample.payload()
            delivered = [Record.from_buffer_copy(recs[i]) for i in range(recs.len())]
            del sample
            sample = receive(m_sub, m_lis, k, PHASE_PLANT_OUT, SENDER_PLANT)
            recs = sample.payload()
            for i in range(recs.len()):
                r = recs[i]
                if r.kind == KIND_LOCAL and r.generator in local:
                    local[r.generator] = (r.f[0], r.f[1])
            del sample
            t0 = time.perf_counter()
            for r in delivered:
                ctrl.receive(r.link, r)
            ctrl.inputs(k, local, u)
            refs = ctrl.references(k) if k >= activate else []
            compute_s.append(time.perf_counter() - t0)
            send(u_pub, u_not, k, PHASE_INPUTS,
                 [Record(NO_LINK, KIND_INPUT, k, g, 0, (ctypes.c_double * 4)(u[g], 0.0, 0.0, 0.0)) for g in ctrl.agents])
            if l_pub is not None and k >= activate:
                send(l_pub, l_not, k, PHASE_REFERENCES,
                     [Record(l, KIND_REFERENCE, st, 0, 0, (ctypes.c_double * 4)(v, 0.0, 0.0, 0.0)) for l, st, v in refs])
    finally:
        # Release the ports, or iceoryx2 keeps the node as dead.
        for p in ports:
            p.delete()
    return compute_s
