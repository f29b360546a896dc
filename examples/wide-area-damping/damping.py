"""A wide-area damping controller outside the simulator, as a device in
the field would be: it reads the plant's synchrophasors over IEEE
C37.118.2 (pyPMU, PyPI `synchrophasor`) and writes storage set-points over
Modbus TCP (pymodbus), both through the run's emulated links.

Law: on every data frame, each unit's set-point is
    u_i = -gain * (omega_i - omega_mean)   (pu on the system base)
clipped to +-limit, where omega_i is generator i's speed (the PMUs'
analog channels omega_pu_Gi) and omega_mean the mean of all of them: the
storage pushes every machine toward the others, damping the swings
between areas. The device enables every unit (coils) once, then writes
all set-points in one request (function 16) per frame.

Usage:
  python damping.py --pmu 127.0.0.1:4712 --modbus 127.0.0.1:1502 [--gain 20] [--limit 0.5]
It connects as soon as the run's ports are up, and ends when the run
closes the PMU stream; it prints what it did to standard error.
"""
import argparse
import collections
import collections.abc
import socket
import sys
import time

# synchrophasor 1.0.x (the PyPI release) still names collections.Sequence,
# which Python 3.10 removed; give it the name back before it loads.
if not hasattr(collections, "Sequence"):
    collections.Sequence = collections.abc.Sequence

from pymodbus.client import ModbusTcpClient  # noqa: E402
from synchrophasor.frame import CommonFrame, DataFrame  # noqa: E402
from synchrophasor.pdc import Pdc  # noqa: E402


def host_port(s):
    host, port = s.rsplit(":", 1)
    return host, int(port)


def connect_pdc(host, port, deadline):
    while True:
        pdc = Pdc(pdc_id=1, pmu_ip=host, pmu_port=port)
        pdc.logger.disabled = True
        pdc.run()
        try:
            pdc.pmu_socket.getpeername()
            return pdc
        except OSError:
            pdc.pmu_socket.close()
            if time.time() > deadline:
                sys.exit(f"no PMU stream at {host}:{port}")
            time.sleep(0.05)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pmu", required=True, help="the run's C37.118 stream, HOST:PORT (tcp)")
    ap.add_argument("--modbus", required=True, help="the run's Modbus TCP server, HOST:PORT")
    ap.add_argument("--gain", type=float, default=20.0, help="pu of storage power per pu of speed difference")
    ap.add_argument("--limit", type=float, default=0.5, help="largest set-point, pu")
    a = ap.parse_args()
    deadline = time.time() + 60
    pdc = connect_pdc(*host_port(a.pmu), deadline)
    cfg = pdc.get_config("cfg2")
    # The speed channels: analog omega_pu_Gi of each PMU, in frame order.
    names = cfg.get_channel_names()
    units = []
    for pmu_channels in names if cfg.get_num_pmu() > 1 else [names]:
        for n in pmu_channels:
            n = n.strip()
            if n.startswith("omega_pu_G"):
                units.append(int(n[len("omega_pu_G"):]) - 1)
    mb_host, mb_port = host_port(a.modbus)
    mb = ModbusTcpClient(mb_host, port=mb_port, timeout=10)
    while not mb.connect():
        if time.time() > deadline:
            sys.exit(f"no Modbus server at {a.modbus}")
        time.sleep(0.05)
    n_units = max(units) + 1
    if mb.write_coils(0, [True] * n_units).isError():
        sys.exit("the run refused to enable the units")
    f32 = mb.DATATYPE.FLOAT32
    pdc.start()
    s, buf, frames = pdc.pmu_socket, b"", 0
    while True:
        chunk = s.recv(65536)
        if not chunk:
            break
        buf += chunk
        while len(buf) >= 4 and len(buf) >= int.from_bytes(buf[2:4], "big"):
            size = int.from_bytes(buf[2:4], "big")
            frame, buf = buf[:size], buf[size:]
            df = CommonFrame.convert2frame(frame, cfg)
            if not isinstance(df, DataFrame):
                continue
            speeds = [w for pmu in df.get_analog() for w in pmu]
            mean = sum(speeds) / len(speeds)
            u = [0.0] * n_units
            for g, w in zip(units, speeds):
                u[g] = max(-a.limit, min(a.limit, -a.gain * (w - mean)))
            regs = []
            for x in u:
                regs += mb.convert_to_registers(x, f32)
            if mb.write_registers(0, regs).isError():
                sys.exit(f"set-points refused at frame {frames}")
            frames += 1
    mb.close()
    print(f"damping: {frames} frames answered for {len(units)} units", file=sys.stderr)


if __name__ == "__main__":
    main()
