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
# Checksums of the exact offset per part and cutter, to diff before and after a change that must
# keep the arithmetic (issue 19's split by phase; plain main).
add_executable(exact_offset_checksum exact_offset_checksum.cpp)
target_link_libraries(exact_offset_checksum PRIVATE cam::cam gbuf::io gbcam_flags)
target_compile_definitions(exact_offset_checksum PRIVATE
  GBCAM_STL_MODELS_DIR="${CMAKE_BINARY_DIR}/_deps/stl-models")
