# gbcam_app — the pipelines behind the subcommands, as a library the tests can call.
# INTERNAL: the command line's glue is not part of the installed package (its headers are in src/).
gbcam_add_module(NAME gbcam_app ALIAS gbcam::app INTERNAL
  SOURCES src/commands.cpp src/cl_tiles.cpp src/job_outputs.cpp src/report.cpp src/render_cmd.cpp src/preview_cmd.cpp src/preview_npr.cpp src/drawings_glue.cpp
          src/send_cmd.cpp src/controller_sim_cmd.cpp src/spindle_cmd.cpp src/demo_stream.cpp src/vfd_file.cpp
  PUBLIC_DEPS cam::jobs cam::cam postproc::postproc gbuf::io gbuf::image gbuf::csgmesh machines::machines machines::sim render::render
  PRIVATE_DEPS nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_include_directories(gbcam_app PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>)
target_compile_definitions(gbcam_app PUBLIC GBCAM_VERSION="${PROJECT_VERSION}")

add_executable(gbcam src/main.cpp)
target_link_libraries(gbcam PRIVATE gbcam_app CLI11::CLI11 gbcam_flags)

# Issue 26: gbcam keys (the file-key reference), --json summaries, report.html.
target_sources(gbcam_app PRIVATE src/keys_cmd.cpp src/report_html.cpp)
install(TARGETS gbcam RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
