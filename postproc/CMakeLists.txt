# postproc — dialects, machine profiles, the G-code writer and reader. Depends on gbuf::toolpath
# only (never geometry).
gbcam_add_module(NAME postproc ALIAS postproc::postproc
  SOURCES src/dialect.cpp src/machine.cpp src/gcode_writer.cpp src/gcode_reader.cpp src/resume.cpp
  PUBLIC_DEPS gbuf::toolpath)
