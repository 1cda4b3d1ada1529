# postproc — dialects and the G-code writer. Depends on cam::toolpath only (never geometry).
gbcam_add_module(NAME postproc ALIAS postproc::postproc
  SOURCES src/dialect.cpp src/gcode_writer.cpp
  PUBLIC_DEPS cam::toolpath)
