# gbuf::io — file I/O (whole-file reads, atomic writes) and the part readers: meshes (STL, OBJ,
# OFF, PLY), CSG trees (OpenSCAD .csg, TOML), volumes (NRRD).
gbcam_add_module(NAME gbuf_io ALIAS gbuf::io
  SOURCES src/file_io.cpp src/mesh_io.cpp src/csg_io.cpp src/volume_io.cpp
  PUBLIC_DEPS gbuf::gbuf
  PRIVATE_DEPS tomlplusplus::tomlplusplus ZLIB::ZLIB)
