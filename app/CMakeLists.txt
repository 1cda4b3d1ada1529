# gbcam_app — the pipelines behind the subcommands, as a library the tests can call.
gbcam_add_module(NAME gbcam_app ALIAS gbcam::app
  SOURCES src/commands.cpp src/cl_tiles.cpp src/job_outputs.cpp src/report.cpp
  PUBLIC_DEPS cam::jobs cam::cam postproc::postproc gbuf::io gbuf::image gbuf::csgmesh
  PRIVATE_DEPS nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_include_directories(gbcam_app PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>)
target_compile_definitions(gbcam_app PUBLIC GBCAM_VERSION="${PROJECT_VERSION}")

add_executable(gbcam src/main.cpp)
target_link_libraries(gbcam PRIVATE gbcam_app CLI11::CLI11 gbcam_flags)
