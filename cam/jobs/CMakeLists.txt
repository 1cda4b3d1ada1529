# cam::jobs — the job value, job files, parts as the runner loads them, and the one runner.
gbcam_add_module(NAME cam_jobs ALIAS cam::jobs
  SOURCES src/part.cpp src/demo_part.cpp src/tool_library.cpp src/machine_file.cpp src/job_file.cpp src/runner.cpp src/cl_map.cpp src/cl_tiles.cpp src/verify.cpp src/send_program.cpp src/helix_fit.cpp
  PUBLIC_DEPS cam::cam postproc::postproc gbuf::gbuf gbuf::toolpath
  PRIVATE_DEPS gbuf::io gbuf::image gbuf::csgmesh tomlplusplus::tomlplusplus)
target_compile_definitions(cam_jobs PRIVATE GBCAM_VERSION="${PROJECT_VERSION}")
