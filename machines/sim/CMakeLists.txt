# machines::sim — simulated controllers for tests and the demo: grbl on a pty or TCP port, and a
# Modbus server acting as a spindle VFD and a PLC-style controller. Uses postproc's strict reader
# to know what a line does.
gbcam_add_module(NAME gbcam_machines_sim ALIAS machines::sim EXPORT_NAME machines_sim
  SOURCES src/grbl_engine.cpp src/grbl_server.cpp src/sim_io.cpp src/modbus_sim.cpp
  PUBLIC_DEPS machines::machines gbuf::toolpath
  PRIVATE_DEPS postproc::postproc PkgConfig::MODBUS)
