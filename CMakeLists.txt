cmake_minimum_required(VERSION 3.25)
project(gbcam VERSION 0.1.0 DESCRIPTION "G-buffer CAM/NC machining toolkit" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GBCAM_BUILD_TESTS "Build the GoogleTest suites" ON)
option(GBCAM_BUILD_BENCH "Build the Google Benchmark targets in bench/" OFF)
option(GBCAM_STRICT "Treat warnings as errors (top-level builds only)" OFF)
option(GBCAM_DEBUG_CHECKS "Enable costly GBUF_DCHECKs (sanitizer lane)" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GbcamHelpers)

# Dependencies: Debian packages only (see scripts/setup.sh). Always CONFIG mode: a later
# find_package(CGAL) would otherwise shadow the config packages with its Find modules.
find_package(Eigen3 3.4 CONFIG REQUIRED NO_MODULE)
find_package(TBB CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
gbcam_fix_openimageio_includes()
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3.11 CONFIG REQUIRED)
find_package(tomlplusplus CONFIG REQUIRED)
find_package(ZLIB REQUIRED)

add_subdirectory(libgbuf)
add_subdirectory(cam)
add_subdirectory(postproc)
add_subdirectory(render)
add_subdirectory(app)

if(GBCAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GBCAM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
