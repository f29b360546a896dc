"""Decodes C37.118.2 frames with pyPMU (PyPI: synchrophasor), a client this
project did not write, and prints what it read as JSON: the configuration
frame's fields and each data frame's raw values.

Usage: python pypmu_decode.py CFG2_FILE DATA_FILE...
"""
import collections
import collections.abc
import json
import sys

# synchrophasor 1.0.x (the PyPI release) still names collections.Sequence,
# which Python 3.10 removed; give it the name back before it loads.
if not hasattr(collections, "Sequence"):
    collections.Sequence = collections.abc.Sequence

from synchrophasor.frame import CommonFrame  # noqa: E402

cfg = CommonFrame.convert2frame(open(sys.argv[1], "rb").read())
out = {
    "type": type(cfg).__name__,
    "id_code": cfg.get_id_code(),
    "time_base": cfg.get_time_base(),
    "num_pmu": cfg.get_num_pmu(),
    "stations": cfg.get_station_name(),
    "channel_names": cfg.get_channel_names(),
    "ph_units": cfg.get_ph_units(),
    "fnom": cfg.get_fnom(),
    "data_rate": cfg.get_data_rate(),
    "data": [],
}
for path in sys.argv[2:]:
    df = CommonFrame.convert2frame(open(path, "rb").read(), cfg)
    out["data"].append({
        "soc": df.get_soc(),
        "frasec": list(df.get_frasec()),
        "stat": df.get_stat(),
        "phasors": df.get_phasors(False),
        "freq": df.get_freq(),
        "dfreq": df.get_dfreq(),
        "analog": df.get_analog(),
        "digital": df.get_digital(),
    })
print(json.dumps(out))
