# Every fuzz target (tests/fuzz/<name>_fuzz.cpp) and the library it drives, NAME=LIBRARY: one list
# for the fuzz build (CMakeLists.txt) and the normal build's replay (replay.cmake). A new target
# is one entry here.
set(GBCAM_FUZZ_TARGETS
  mesh=gbuf::io
  gcode=postproc::postproc
  csg=gbuf::io
  nrrd=gbuf::io
  app_toml=cam::jobs
  grbl=machines::machines
  scene=render::render)
# Calls fn(NAME LIBRARY) for each target.
macro(gbcam_each_fuzz_target fn)
  foreach(entry IN LISTS GBCAM_FUZZ_TARGETS)
    string(REPLACE "=" ";" pair "${entry}")
    list(GET pair 0 fuzz_name)
    list(GET pair 1 fuzz_lib)
    cmake_language(CALL ${fn} ${fuzz_name} ${fuzz_lib})
  endforeach()
endmacro()
