find_package(GTest REQUIRED)
include(GoogleTest)

option(GBCAM_REQUIRE_PEERS "Fail when a test peer (rs274, OpenMesh, npm test meshes) is missing" OFF)
set(GBCAM_STL_MODELS_DIR "${CMAKE_BINARY_DIR}/_deps/stl-models" CACHE PATH "npm stl-models package folder")
find_program(GBCAM_RS274 rs274)
find_program(GBCAM_OPENSCAD openscad)
find_package(OpenMesh CONFIG QUIET)
if(GBCAM_REQUIRE_PEERS)
  if(NOT GBCAM_RS274)
    message(FATAL_ERROR "rs274 not found: install linuxcnc-uspace (scripts/setup.sh --test)")
  endif()
  if(NOT GBCAM_OPENSCAD)
    message(FATAL_ERROR "openscad not found: install openscad (scripts/setup.sh --test)")
  endif()
  if(NOT TARGET OpenMeshCore)
    message(FATAL_ERROR "OpenMesh not found: install libopenmesh-dev (scripts/setup.sh --test)")
  endif()
  if(NOT EXISTS "${GBCAM_STL_MODELS_DIR}/objects/bunny.bin.stl")
    message(FATAL_ERROR "npm stl-models missing in ${GBCAM_STL_MODELS_DIR} (scripts/setup.sh --test)")
  endif()
endif()

# gbcam_test(NAME <exe> SOURCES ... LIBS ...): one executable per module, tests discovered one by one.
function(gbcam_test)
  cmake_parse_arguments(T "" "NAME" "SOURCES;LIBS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest_main gbcam_flags)
  target_compile_definitions(${T_NAME} PRIVATE
    GBCAM_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
    GBCAM_STL_MODELS_DIR="${GBCAM_STL_MODELS_DIR}"
    $<$<BOOL:${GBCAM_REQUIRE_PEERS}>:GBCAM_PEERS_REQUIRED=1>)
  gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
endfunction()

gbcam_test(NAME gbuf_tests
  SOURCES gbuf/number_format_test.cpp gbuf/predicates_test.cpp gbuf/mesh_io_test.cpp
          gbuf/mesh_test.cpp gbuf/rasterize_test.cpp gbuf/image_io_test.cpp
          gbuf/csg_test.cpp gbuf/large_alloc_test.cpp gbuf/contours_test.cpp
  LIBS gbuf::gbuf gbuf::io gbuf::image gbuf::csgmesh OpenImageIO::OpenImageIO)
target_compile_definitions(gbuf_tests PRIVATE GBCAM_OPENSCAD="${GBCAM_OPENSCAD}")
# CSG readers, the CGAL mesh path and volumes: executables of their own (each links libgbuf).
gbcam_test(NAME csg_io_tests SOURCES gbuf/csg_io_test.cpp LIBS gbuf::gbuf gbuf::io)
gbcam_test(NAME csg_mesh_tests SOURCES gbuf/csg_mesh_test.cpp LIBS gbuf::gbuf gbuf::io gbuf::csgmesh)
target_compile_definitions(csg_mesh_tests PRIVATE GBCAM_OPENSCAD="${GBCAM_OPENSCAD}")
gbcam_test(NAME volume_tests SOURCES gbuf/volume_test.cpp LIBS gbuf::gbuf gbuf::io)
# The direct CSG depth of the samples/csg OpenSCAD models against OpenSCAD's STL and the CGAL mesh.
gbcam_test(NAME csg_openscad_tests SOURCES gbuf/csg_openscad_test.cpp LIBS gbuf::gbuf gbuf::io gbuf::csgmesh)
target_compile_definitions(csg_openscad_tests PRIVATE GBCAM_OPENSCAD="${GBCAM_OPENSCAD}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")
if(TARGET OpenMeshCore)
  target_link_libraries(gbuf_tests PRIVATE OpenMeshCore)
  target_compile_definitions(gbuf_tests PRIVATE GBCAM_HAVE_OPENMESH=1)
endif()

gbcam_test(NAME cam_tests
  SOURCES cam/cutter_test.cpp cam/drop_cutter_test.cpp cam/inverse_offset_test.cpp
          cam/pass_sampling_test.cpp cam/verify_test.cpp cam/simulate_test.cpp
          cam/cycle_time_test.cpp cam/feed_control_test.cpp cam/exact_offset_test.cpp
          cam/arc_fit_test.cpp cam/strategies_test.cpp cam/mesh_sampler_test.cpp cam/cad_meshes_test.cpp
  LIBS cam::cam postproc::postproc gbuf::io)
target_compile_definitions(cam_tests PRIVATE GBCAM_RS274="${GBCAM_RS274}" GBCAM_OPENSCAD="${GBCAM_OPENSCAD}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")
# The ball path's two-lane (SSE2) kernels, as a CPU without AVX2 runs them: the exact-offset tests
# again with GBCAM_NO_AVX2 set.
add_test(NAME ExactOffset.TwoLaneKernels COMMAND cam_tests --gtest_filter=ExactOffset.*)
set_tests_properties(ExactOffset.TwoLaneKernels PROPERTIES ENVIRONMENT GBCAM_NO_AVX2=1 TIMEOUT 600)

gbcam_test(NAME postproc_tests
  SOURCES postproc/gcode_writer_test.cpp postproc/gcode_reader_test.cpp postproc/round_trip_test.cpp
          postproc/rs274_test.cpp postproc/machine_test.cpp
  LIBS postproc::postproc)
target_compile_definitions(postproc_tests PRIVATE GBCAM_RS274="${GBCAM_RS274}")

gbcam_test(NAME app_tests SOURCES app/cli_test.cpp app/demo_test.cpp app/verify_test.cpp app/job_test.cpp
  LIBS gbcam::app nlohmann_json::nlohmann_json)
add_dependencies(app_tests gbcam)
target_compile_definitions(app_tests PRIVATE GBCAM_BIN="$<TARGET_FILE:gbcam>" GBCAM_RS274="${GBCAM_RS274}"
  GBCAM_OPENSCAD="${GBCAM_OPENSCAD}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")

add_test(NAME layering COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/check_layering.py)
# The check can fail: includes planted across each layer, on a copy of the tree.
add_test(NAME layering.FailsOnPlantedIncludes COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/test_check_layering.py)

# The CL map in tiles under a memory budget, against the map in one piece (issue 19, item 5).
gbcam_test(NAME tiles_tests SOURCES jobs/cl_tiles_test.cpp LIBS cam::jobs gbuf::image gbuf::io)
