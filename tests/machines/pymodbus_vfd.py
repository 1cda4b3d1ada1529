#!/usr/bin/python3
"""A spindle drive speaking the Delta protocol (AutomationDirect GS20 style) on pymodbus 3.0, an
independent Modbus server for gbcam's VFD driver tests.

Usage: pymodbus_vfd.py PORT [--refuse-multi]
Prints "ready PORT" once it listens on 127.0.0.1:PORT, then serves until killed.

Holding registers, 0-based PDU addresses (unit 1):
  0x2000 command (bits 1-0: 01 stop, 10 run; bits 5-4: 01 forward, 10 reverse)
  0x2001 frequency set-point, 0.01 Hz
  0x2002 bit 1: fault reset
  0x2100 error code   0x2101 status (bits 1-0: 11 running, 00 stopped; bit 4 reverse)
  0x2103 output frequency, 0.01 Hz (ramps to the set-point at 200 Hz/s)
  0x2104 output current, 0.01 A
  0x3000 count of function-16 writes seen, 0x3001 count of function-06 writes (for the test)
  0x3002 write 1 to trip the drive (error code 7, over-current)
--refuse-multi: function 16 is answered with exception 1 (illegal function), as drives that
take only functions 03/06 do.
"""
import asyncio
import sys

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server import StartAsyncTcpServer

RAMP_HZ_PER_S = 200.0
TICK_S = 0.02


class Drive(ModbusSlaveContext):
    """The register file with a drive's reactions to writes."""

    def __init__(self):
        super().__init__(hr=ModbusSequentialDataBlock(0, [0] * 0x3010), zero_mode=True)
        self.running = False
        self.reverse = False
        self.fault = 0
        self.out_hz = 0.0

    def reg(self, address):
        return super().getValues(3, address, 1)[0]

    def put(self, address, value):
        super().setValues(6, address, [int(value) & 0xFFFF])

    def setValues(self, fc_as_hex, address, values):
        super().setValues(fc_as_hex, address, values)
        if fc_as_hex == 16:
            self.put(0x3000, self.reg(0x3000) + 1)
        elif fc_as_hex == 6:
            self.put(0x3001, self.reg(0x3001) + 1)
        for i, v in enumerate(values):
            a = address + i
            if a == 0x2000:
                run = v & 0x3
                if run == 2 and not self.fault:
                    self.running = True
                    self.reverse = ((v >> 4) & 0x3) == 2
                elif run == 1:
                    self.running = False
            elif a == 0x2002 and v & 0x2:
                self.fault = 0
            elif a == 0x3002 and v == 1:
                self.fault = 7
                self.running = False
        self.publish()

    def publish(self):
        self.put(0x2100, self.fault)
        status = (0x3 if self.running else 0) | (0x10 if self.running and self.reverse else 0)
        self.put(0x2101, status)
        self.put(0x2103, round(self.out_hz * 100))
        amps = 0.5 + 0.01 * self.out_hz if self.out_hz > 0 else 0.0
        self.put(0x2104, round(amps * 100))

    def tick(self):
        target = self.reg(0x2001) / 100.0 if self.running else 0.0
        step = RAMP_HZ_PER_S * TICK_S
        if self.out_hz < target:
            self.out_hz = min(target, self.out_hz + step)
        elif self.out_hz > target:
            self.out_hz = max(target, self.out_hz - step)
        self.publish()


async def main():
    port = int(sys.argv[1])
    drive = Drive()
    context = ModbusServerContext(slaves={1: drive}, single=False)
    server = await StartAsyncTcpServer(context=context, address=("127.0.0.1", port), defer_start=True)
    if "--refuse-multi" in sys.argv:
        # The server's request table without "write multiple registers": pymodbus then answers
        # function 16 with an illegal-function exception.
        server.decoder._ServerDecoder__lookup.pop(16, None)

    async def ramp():
        while True:
            drive.tick()
            await asyncio.sleep(TICK_S)

    asyncio.ensure_future(ramp())
    task = asyncio.ensure_future(server.serve_forever())
    await asyncio.sleep(0.2)
    print(f"ready {port}", flush=True)
    await task


if __name__ == "__main__":
    asyncio.run(main())
