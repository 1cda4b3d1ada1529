find_package(GTest REQUIRED)
include(GoogleTest)

option(GBCAM_REQUIRE_PEERS "Fail when a test peer (rs274, OpenMesh, npm test meshes) is missing" OFF)
set(GBCAM_STL_MODELS_DIR "${CMAKE_BINARY_DIR}/_deps/stl-models" CACHE PATH "npm stl-models package folder")
find_program(GBCAM_RS274 rs274)
find_program(GBCAM_OPENSCAD openscad)
find_program(GBCAM_CHROMIUM chromium)
find_package(OpenMesh CONFIG QUIET)
if(GBCAM_REQUIRE_PEERS)
  if(NOT GBCAM_RS274)
    message(FATAL_ERROR "rs274 not found: install linuxcnc-uspace (scripts/setup.sh --test)")
  endif()
  if(NOT GBCAM_OPENSCAD)
    message(FATAL_ERROR "openscad not found: install openscad (scripts/setup.sh --test)")
  endif()
  if(NOT GBCAM_CHROMIUM)
    message(FATAL_ERROR "chromium not found: install chromium (scripts/setup.sh --test)")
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
          gbuf/csg_conservative_test.cpp
  LIBS gbuf::gbuf gbuf::io gbuf::image gbuf::csgmesh OpenImageIO::OpenImageIO)
target_compile_definitions(gbuf_tests PRIVATE GBCAM_OPENSCAD="${GBCAM_OPENSCAD}")
# CSG readers, the CGAL mesh path and volumes: executables of their own (each links libgbuf).
gbcam_test(NAME csg_io_tests SOURCES gbuf/csg_io_test.cpp LIBS gbuf::gbuf gbuf::io)
target_compile_definitions(csg_io_tests PRIVATE GBCAM_OPENSCAD="${GBCAM_OPENSCAD}")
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
          cam/ops2d_test.cpp
  LIBS cam::cam postproc::postproc gbuf::io)
target_compile_definitions(cam_tests PRIVATE GBCAM_RS274="${GBCAM_RS274}" GBCAM_OPENSCAD="${GBCAM_OPENSCAD}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")
# The ball path's two-lane (SSE2) kernels, as a CPU without AVX2 runs them: the exact-offset tests
# again with GBCAM_NO_AVX2 set.
add_test(NAME ExactOffset.TwoLaneKernels COMMAND cam_tests --gtest_filter=ExactOffset.*)
set_tests_properties(ExactOffset.TwoLaneKernels PROPERTIES ENVIRONMENT GBCAM_NO_AVX2=1 TIMEOUT 600)

# Independent references for every cutter (closed forms, the tool sampled as points, stamping)
# and planted formula errors they must reject: shares no code with cam's profile functions.
gbcam_test(NAME cam_reference_tests SOURCES cam/independent_cutter_test.cpp LIBS cam::cam gbuf::io)

# The TSan lane (scripts/sanitize.sh): the threaded kernels' tests alone, so the sanitized build
# compiles four test files, not cam_tests' twelve.
if(GBCAM_SANITIZE MATCHES "thread")
  gbcam_test(NAME cam_threaded_tests
    SOURCES cam/exact_offset_test.cpp cam/inverse_offset_test.cpp cam/verify_test.cpp cam/simulate_test.cpp
    LIBS cam::cam postproc::postproc gbuf::io)
  target_compile_definitions(cam_threaded_tests PRIVATE GBCAM_RS274="${GBCAM_RS274}")
endif()

gbcam_test(NAME postproc_tests
  SOURCES postproc/gcode_writer_test.cpp postproc/gcode_reader_test.cpp postproc/round_trip_test.cpp
          postproc/rs274_test.cpp postproc/machine_test.cpp postproc/resume_test.cpp postproc/setup_post_test.cpp
          postproc/reader_lang_test.cpp
  LIBS postproc::postproc)
target_compile_definitions(postproc_tests PRIVATE GBCAM_RS274="${GBCAM_RS274}")

# Every dialect's program read back by rs274 against the input toolpath's geometry, planted
# post errors, and rs274 as a differential peer of the reader.
gbcam_test(NAME postproc_reference_tests SOURCES postproc/post_vs_input_test.cpp LIBS postproc::postproc)
target_compile_definitions(postproc_reference_tests PRIVATE GBCAM_RS274="${GBCAM_RS274}")

gbcam_test(NAME app_tests SOURCES app/cli_test.cpp app/demo_test.cpp app/verify_test.cpp app/job_test.cpp app/machines_cli_test.cpp
  app/setup_test.cpp
  app/ops2d_job_test.cpp
  app/default_holes_test.cpp
  LIBS gbcam::app nlohmann_json::nlohmann_json)
add_dependencies(app_tests gbcam)
target_compile_definitions(app_tests PRIVATE GBCAM_BIN="$<TARGET_FILE:gbcam>" GBCAM_RS274="${GBCAM_RS274}"
  GBCAM_OPENSCAD="${GBCAM_OPENSCAD}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")

# Nothing lost on a kill: gbcam mill interrupted by SIGTERM/SIGINT mid-run.
gbcam_test(NAME app_interrupt_tests SOURCES app/interrupt_test.cpp LIBS postproc::postproc)
add_dependencies(app_interrupt_tests gbcam)
target_compile_definitions(app_interrupt_tests PRIVATE GBCAM_BIN="$<TARGET_FILE:gbcam>"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")

# CSG trees and volumes from any view (gbuf/view_rays.h; issue 20).
gbcam_test(NAME gbuf_view_tests SOURCES gbuf/view_rays_test.cpp LIBS gbuf::gbuf)

# render/: views from any camera and NPR line drawings (issue 20).
gbcam_test(NAME render_npr_tests
  SOURCES render/ground_truth_test.cpp render/view_test.cpp render/npr_ops_test.cpp render/svg_chromium_test.cpp
  LIBS render::render gbuf::io gbuf::image OpenImageIO::OpenImageIO)
target_compile_definitions(render_npr_tests PRIVATE GBCAM_OPENSCAD="${GBCAM_OPENSCAD}" GBCAM_CHROMIUM="${GBCAM_CHROMIUM}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")

# gbcam preview and the drawings mill runs write (issue 20), through the command line.
gbcam_test(NAME preview_cli_tests SOURCES app/preview_test.cpp LIBS nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO)
add_dependencies(preview_cli_tests gbcam)
target_compile_definitions(preview_cli_tests PRIVATE GBCAM_BIN="$<TARGET_FILE:gbcam>" PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")

add_test(NAME layering COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/check_layering.py)
# The check can fail: includes planted across each layer, on a copy of the tree.
add_test(NAME layering.FailsOnPlantedIncludes COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/test_check_layering.py)

# The photoreal renderer (issue 21): closed forms, light clipping, ray-oriented buffers, scenes.
gbcam_test(NAME render_tests
  SOURCES render/light_test.cpp render/buffer_test.cpp render/render_test.cpp
  LIBS render::render)
# The cross scan buffer (issue 22) against exact polygon booleans (Clipper 1 on scaled integers:
# libpolyclipping-dev, a test peer).
find_package(PkgConfig REQUIRED)
pkg_check_modules(POLYCLIPPING REQUIRED IMPORTED_TARGET polyclipping)
gbcam_test(NAME xscan_tests SOURCES render/cross_scan_test.cpp
  LIBS render::render PkgConfig::POLYCLIPPING TBB::tbb)
# Rendering from the buffer: a 10^5-triangle part, two-pass shadows, textures, the tent filter,
# 8x re-rendering and the scene keys, against the same booleans and the tests' own projection.
gbcam_test(NAME exact_render_tests SOURCES render/exact_render_test.cpp
  LIBS render::render PkgConfig::POLYCLIPPING)
# gbcam render / preview --style photo from the command line (issue 21).
gbcam_test(NAME render_cli_tests SOURCES app/render_cli_test.cpp LIBS render::render)
add_dependencies(render_cli_tests gbcam)
target_compile_definitions(render_cli_tests PRIVATE GBCAM_BIN="$<TARGET_FILE:gbcam>" PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")
# machines: links, the grbl streamer and the Modbus devices against the simulators (machines/sim)
# and Debian's Modbus peers (mbpoll, socat, python3-pymodbus).
find_program(GBCAM_MBPOLL mbpoll)
find_program(GBCAM_SOCAT socat)
# pymodbus from Debian's python3 (a pyenv or venv python elsewhere on PATH would lack it); its
# server module needs python3-serial and python3-serial-asyncio.
find_program(GBCAM_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
set(GBCAM_PYMODBUS_PYTHON "")
if(GBCAM_DEBIAN_PYTHON3)
  execute_process(COMMAND ${GBCAM_DEBIAN_PYTHON3} -c "import pymodbus.server" RESULT_VARIABLE pymodbus_rc OUTPUT_QUIET ERROR_QUIET)
  if(pymodbus_rc EQUAL 0)
    set(GBCAM_PYMODBUS_PYTHON ${GBCAM_DEBIAN_PYTHON3})
  endif()
endif()
if(GBCAM_REQUIRE_PEERS)
  if(NOT GBCAM_MBPOLL OR NOT GBCAM_SOCAT)
    message(FATAL_ERROR "mbpoll or socat not found: install them (scripts/setup.sh --test)")
  endif()
  if(NOT GBCAM_PYMODBUS_PYTHON)
    message(FATAL_ERROR "/usr/bin/python3 cannot import pymodbus.server: install python3-pymodbus python3-serial python3-serial-asyncio (scripts/setup.sh --test)")
  endif()
endif()
gbcam_test(NAME machines_tests
  SOURCES machines/stream_test.cpp machines/fault_test.cpp machines/modbus_test.cpp machines/protocol_test.cpp
          machines/engine_test.cpp machines/streamer_test.cpp
  LIBS machines::machines machines::sim postproc::postproc)
target_compile_definitions(machines_tests PRIVATE GBCAM_MBPOLL="${GBCAM_MBPOLL}" GBCAM_SOCAT="${GBCAM_SOCAT}"
  GBCAM_PYMODBUS_PYTHON="${GBCAM_PYMODBUS_PYTHON}" GBCAM_TEST_SOURCE="${CMAKE_CURRENT_SOURCE_DIR}")
# The CL map in tiles under a memory budget, against the map in one piece (issue 19, item 5).
gbcam_test(NAME tiles_tests SOURCES jobs/cl_tiles_test.cpp LIBS cam::jobs gbuf::image gbuf::io)

# Issue 26: progress under a pty, --json against report.json, report.html in headless Chromium,
# and the key reference (docs/keys.md) against the job and scene readers.
gbcam_test(NAME app_report_tests SOURCES app/report_test.cpp
  LIBS cam::jobs render::render nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO)
add_dependencies(app_report_tests gbcam)
target_compile_definitions(app_report_tests PRIVATE GBCAM_BIN="$<TARGET_FILE:gbcam>" GBCAM_CHROMIUM="${GBCAM_CHROMIUM}"
  PROJECT_SOURCE="${PROJECT_SOURCE_DIR}")
# The installed package (issue 26): `cmake --install` into a temporary prefix, a consumer project
# built against it with find_package(gbcam) computes a CL map and checks it against a closed form,
# and the installed Python package imports (tests/consumer/run_consumer.cmake).
# (Not in sanitizer or fuzz builds: a consumer would have to link their runtimes.)
if(NOT GBCAM_SANITIZE AND NOT GBCAM_FUZZ)
  add_test(NAME Consumer.FindPackageClMap COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DWORK_DIR=${CMAKE_BINARY_DIR}/consumer-test -DCXX=${CMAKE_CXX_COMPILER}
    -DLAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER} -DPYTHON=$<$<BOOL:${GBCAM_WITH_PYTHON}>:${GBCAM_PYTHON3}>
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
  set_tests_properties(Consumer.FindPackageClMap PROPERTIES TIMEOUT 600)
endif()

# The Python module (python/): its pytest suite against the build tree's package.
if(GBCAM_WITH_PYTHON)
  execute_process(COMMAND ${GBCAM_PYTHON3} -c "import pytest, numpy" RESULT_VARIABLE pytest_rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT pytest_rc EQUAL 0 AND GBCAM_REQUIRE_PEERS)
    message(FATAL_ERROR "${GBCAM_PYTHON3} cannot import pytest and numpy: install python3-pytest python3-numpy (scripts/setup.sh)")
  endif()
  add_test(NAME Python.pytest COMMAND ${GBCAM_PYTHON3} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(Python.pytest PROPERTIES TIMEOUT 600 ENVIRONMENT
    "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_BINARY_DIR}/python;GBCAM_BIN=$<TARGET_FILE:gbcam>;GBCAM_STL_MODELS_DIR=${GBCAM_STL_MODELS_DIR};GBCAM_SOURCE=${PROJECT_SOURCE_DIR}")
endif()

# Every fuzz target's seeds and regressions, replayed once in this build (tests/fuzz/replay.cmake;
# the fuzz build itself runs them under libFuzzer with ASan + UBSan).
if(NOT GBCAM_FUZZ)
  include(${CMAKE_CURRENT_SOURCE_DIR}/fuzz/replay.cmake)
endif()
