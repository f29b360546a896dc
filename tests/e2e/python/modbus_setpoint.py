"""A Modbus TCP device (pymodbus, PyPI) setting G3's storage set-point in a
running real-time run: connects (retrying until the run's server is up),
writes 0.2 pu to registers 4-5, enables coil 2, tries a set-point beyond
the limit (exception 3 expected), and prints what it saw as JSON.

Usage: python modbus_setpoint.py PORT
"""
import json
import sys
import time

from pymodbus.client import ModbusTcpClient

port = int(sys.argv[1])
deadline = time.time() + 60
c = ModbusTcpClient("127.0.0.1", port=port, timeout=10)
while not c.connect():
    if time.time() > deadline:
        sys.exit("the run's Modbus server never came up")
    time.sleep(0.05)
f32 = c.DATATYPE.FLOAT32
out = {}
out["write"] = c.write_registers(4, c.convert_to_registers(0.2, f32)).isError()
out["enable"] = c.write_coil(2, True).isError()
r = c.write_registers(4, c.convert_to_registers(1e6, f32))
out["too_big"] = r.exception_code if r.isError() else None
out["read"] = c.convert_from_registers(c.read_holding_registers(4, count=2).registers, f32)
c.close()
print(json.dumps(out))
