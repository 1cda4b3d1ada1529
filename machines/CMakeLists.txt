# machines::machines — links (serial, pty, TCP), the grbl streaming protocol, Modbus devices
# (spindle VFDs, the PLC-style job link). Knows no geometry and no G-code dialect: it streams
# lines and reports controller state. libmodbus stays private (no libmodbus type in a header).
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
gbcam_add_module(NAME gbcam_machines ALIAS machines::machines
  SOURCES src/link.cpp src/grbl.cpp src/streamer.cpp src/modbus.cpp src/vfd.cpp src/plc.cpp
  PUBLIC_DEPS gbuf::toolpath
  PRIVATE_DEPS PkgConfig::MODBUS)

add_subdirectory(sim)
