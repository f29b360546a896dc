"""A Modbus TCP client this project did not write (pymodbus, PyPI) against
the set-point server: writes and reads as a PLC or a controller would and
prints what it saw as JSON.

Usage: python pymodbus_client.py PORT
"""
import json
import sys

from pymodbus.client import ModbusTcpClient

c = ModbusTcpClient("127.0.0.1", port=int(sys.argv[1]), timeout=10)
assert c.connect(), "cannot connect"
out = {}
f32 = c.DATATYPE.FLOAT32
# G3's set-point (registers 4 and 5), then read back both words.
r = c.write_registers(4, c.convert_to_registers(0.25, f32))
out["write_g3"] = r.isError()
r = c.read_holding_registers(0, count=6)
out["read"] = r.registers
out["read_g3"] = c.convert_from_registers(r.registers[4:6], f32)
# Enable G3's unit (coil 2) and read the coils.
out["coil"] = c.write_coil(2, True).isError()
out["coils"] = c.read_coils(0, count=4).bits[:4]
# Beyond G3's limit: exception 3, nothing changes.
r = c.write_registers(4, c.convert_to_registers(99.0, f32))
out["too_big"] = r.exception_code if r.isError() else None
# Half a float (one register): exception 2.
r = c.write_registers(5, [0])
out["half"] = r.exception_code if r.isError() else None
# An address beyond the map: exception 2.
r = c.read_holding_registers(100, count=2)
out["beyond"] = r.exception_code if r.isError() else None
# A function the server does not serve (input registers): exception 1.
r = c.read_input_registers(0, count=2)
out["function"] = r.exception_code if r.isError() else None
out["after"] = c.convert_from_registers(c.read_holding_registers(4, count=2).registers, f32)
c.close()
print(json.dumps(out))
