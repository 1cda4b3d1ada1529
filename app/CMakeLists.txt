# gbcam_app — the pipelines behind the subcommands, as a library the tests can call.
gbcam_add_module(NAME gbcam_app ALIAS gbcam::app
  SOURCES src/commands.cpp src/demo_part.cpp src/job.cpp src/machine_file.cpp src/pipeline.cpp src/report.cpp src/tool_library.cpp src/verify_job.cpp
          src/preview_cmd.cpp src/drawings_glue.cpp
  PUBLIC_DEPS cam::cam postproc::postproc gbuf::io gbuf::image gbuf::csgmesh render::render
  PRIVATE_DEPS nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_include_directories(gbcam_app PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>)
target_compile_definitions(gbcam_app PUBLIC GBCAM_VERSION="${PROJECT_VERSION}")

add_executable(gbcam src/main.cpp)
target_link_libraries(gbcam PRIVATE gbcam_app CLI11::CLI11 gbcam_flags)
