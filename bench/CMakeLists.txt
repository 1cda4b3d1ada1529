# Benchmarks (off by default, never a CI gate): -DGBCAM_BUILD_BENCH=ON, then bench/run.sh.
find_package(benchmark CONFIG REQUIRED)
add_executable(inverse_offset_bench inverse_offset_bench.cpp)
target_link_libraries(inverse_offset_bench PRIVATE cam::cam gbuf::io benchmark::benchmark gbcam_flags)
target_compile_definitions(inverse_offset_bench PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
find_package(TBB REQUIRED)
add_executable(sweep_bench sweep_bench.cpp)
target_link_libraries(sweep_bench PRIVATE cam::cam gbuf::io TBB::tbb benchmark::benchmark gbcam_flags)
target_compile_definitions(sweep_bench PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
add_executable(exact_offset_bench exact_offset_bench.cpp)
target_link_libraries(exact_offset_bench PRIVATE cam::cam gbuf::io benchmark::benchmark gbcam_flags)
target_compile_definitions(exact_offset_bench PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
find_program(GBCAM_OPENSCAD_BENCH openscad REQUIRED)
add_executable(csg_bench csg_bench.cpp)
target_link_libraries(csg_bench PRIVATE gbuf::gbuf gbuf::io gbuf::csgmesh benchmark::benchmark gbcam_flags)
target_compile_definitions(csg_bench PRIVATE GBCAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GBCAM_OPENSCAD="${GBCAM_OPENSCAD_BENCH}")
# Arc fitting against one-sided simplification on a raster finish of the bunny (plain main).
add_executable(arcfit_bench arcfit_bench.cpp)
target_link_libraries(arcfit_bench PRIVATE cam::cam gbuf::io postproc::postproc TBB::tbb gbcam_flags)
target_compile_definitions(arcfit_bench PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
# The exact move check against checking a move by sampling the exact CL along it (plain main).
add_executable(mesh_sampler_bench mesh_sampler_bench.cpp)
target_link_libraries(mesh_sampler_bench PRIVATE cam::cam gbuf::io gbcam_flags)
target_compile_definitions(mesh_sampler_bench PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
# Photoreal renderer (issue 21): exact soft shadows against its Monte Carlo mode (plain main).
add_executable(render_bench render_bench.cpp)
target_link_libraries(render_bench PRIVATE render::render TBB::tbb gbcam_flags)
# Streaming throughput and planner starvation on the simulated grbl: character counting against
# send-response (plain main; machine time from the simulator's virtual clock).
add_executable(streaming_bench streaming_bench.cpp)
target_link_libraries(streaming_bench PRIVATE machines::machines machines::sim gbcam_flags)
# NPR operators per megapixel on one thread beside the view's G-buffer (issue 20; plain main).
add_executable(npr_bench npr_bench.cpp)
target_link_libraries(npr_bench PRIVATE render::render gbuf::io TBB::tbb gbcam_flags)
target_compile_definitions(npr_bench PRIVATE GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models"
  GBCAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GBCAM_OPENSCAD="${GBCAM_OPENSCAD_BENCH}")
# Cross scan buffer (issue 22): exact anti-aliasing against 16/64/256-sample supersampling, both
# against exact polygon booleans (Clipper 1, the tests' reference; plain main).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(BENCH_POLYCLIPPING QUIET IMPORTED_TARGET polyclipping)
endif()
if(TARGET PkgConfig::BENCH_POLYCLIPPING)
  add_executable(xscan_bench xscan_bench.cpp)
  target_link_libraries(xscan_bench PRIVATE render::render PkgConfig::BENCH_POLYCLIPPING gbcam_flags)
endif()
# Checksums of the exact offset per part and cutter, to diff before and after a change that must
# keep the arithmetic (issue 19's split by phase; plain main).
add_executable(exact_offset_checksum exact_offset_checksum.cpp)
target_link_libraries(exact_offset_checksum PRIVATE cam::cam gbuf::io gbcam_flags)
target_compile_definitions(exact_offset_checksum PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
