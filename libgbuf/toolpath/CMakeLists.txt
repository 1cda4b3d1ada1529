# gbuf::toolpath — the Toolpath and Program value types; gbuf::base only, so postproc and
# machines use them without geometry.
gbcam_add_module(NAME gbuf_toolpath ALIAS gbuf::toolpath
  SOURCES src/toolpath.cpp src/program.cpp
  PUBLIC_DEPS gbuf::base)
