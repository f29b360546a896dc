"""A phasor data concentrator reading a run's C37.118.2 stream with pyPMU
(PyPI: synchrophasor), a client this project did not write.

  python pmu_pdc.py tcp PORT [IDCODE]
                               connect (retrying until the run's PMU port
                               is up) with pyPMU's Pdc, ask the header and
                               CFG-2, send a command frame the stream must
                               refuse (a bad CRC), ask CFG-3 (kept raw, as hex:
                               pyPMU cannot decode it), start the data and
                               decode every frame until the run closes it.
  python pmu_pdc.py udp        bind a UDP port, print it on the first line,
                               decode every datagram (CFG-2 and data frames)
                               until standard input closes.

Prints JSON: the header, the configuration and every data frame's values.
"""
import collections
import collections.abc
import json
import select
import socket
import sys
import time

# synchrophasor 1.0.x (the PyPI release) still names collections.Sequence,
# which Python 3.10 removed; give it the name back before it loads.
if not hasattr(collections, "Sequence"):
    collections.Sequence = collections.abc.Sequence

from synchrophasor.frame import CommandFrame, CommonFrame, ConfigFrame2, DataFrame  # noqa: E402
from synchrophasor.pdc import Pdc  # noqa: E402


def values(df):
    return {
        "soc": df.get_soc(),
        "frasec": list(df.get_frasec()),
        "stat": df.get_stat(),
        "phasors": df.get_phasors(False),
        "freq": df.get_freq(),
        "dfreq": df.get_dfreq(),
        "analog": df.get_analog(),
        "digital": df.get_digital(),
    }


def config(cfg):
    return {
        "id_code": cfg.get_id_code(),
        "time_base": cfg.get_time_base(),
        "num_pmu": cfg.get_num_pmu(),
        "stations": cfg.get_station_name(),
        "channel_names": cfg.get_channel_names(),
        "data_rate": cfg.get_data_rate(),
    }


def tcp(port, idcode):
    deadline = time.time() + 120
    while True:
        pdc = Pdc(pdc_id=idcode, pmu_ip="127.0.0.1", pmu_port=port)
        pdc.logger.disabled = True
        pdc.run()
        try:
            pdc.pmu_socket.getpeername()
            break
        except OSError:
            pdc.pmu_socket.close()
            if time.time() > deadline:
                sys.exit("the run's PMU port never came up")
            time.sleep(0.05)
    out = {"header": pdc.get_header().get_header()}
    cfg = pdc.get_config("cfg2")
    out["config"] = config(cfg)
    s = pdc.pmu_socket
    bad = bytearray(CommandFrame(idcode, "cfg2").convert2bytes())
    bad[-1] ^= 0xFF
    s.sendall(bytes(bad))
    s.sendall(CommandFrame(idcode, "cfg3").convert2bytes())
    buf = b""
    while len(buf) < 4 or len(buf) < int.from_bytes(buf[2:4], "big"):
        buf += s.recv(65536)
    size = int.from_bytes(buf[2:4], "big")
    out["cfg3"], buf = buf[:size].hex(), buf[size:]
    pdc.start()
    out["frames"] = []
    while True:
        chunk = s.recv(65536)
        if not chunk:
            break
        buf += chunk
        while len(buf) >= 4:
            size = int.from_bytes(buf[2:4], "big")
            if len(buf) < size:
                break
            frame, buf = buf[:size], buf[size:]
            df = CommonFrame.convert2frame(frame, cfg)
            if isinstance(df, DataFrame):
                out["frames"].append(values(df))
    return out


def udp():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(("127.0.0.1", 0))
    print(s.getsockname()[1], flush=True)
    out = {"frames": [], "configs": 0, "undecoded": 0}
    cfg = None
    stdin_open = True
    while True:
        ready, _, _ = select.select([s] + ([sys.stdin] if stdin_open else []), [], [], 0.2)
        if sys.stdin in ready and not sys.stdin.readline():
            stdin_open = False
        if s in ready:
            frame, _ = s.recvfrom(65536)
            try:
                f = CommonFrame.convert2frame(frame, cfg)
            except Exception:
                out["undecoded"] += 1
                continue
            if isinstance(f, ConfigFrame2):
                cfg = f
                out["configs"] += 1
                out["config"] = config(f)
            elif isinstance(f, DataFrame):
                out["frames"].append(values(f))
        elif not stdin_open:
            break
    return out


if sys.argv[1] == "tcp":
    print(json.dumps(tcp(int(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 1)))
else:
    print(json.dumps(udp()))
