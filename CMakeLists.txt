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
# Sanitizer lane (scripts/sanitize.sh): "address,undefined" or "thread", on every target.
set(GBCAM_SANITIZE "" CACHE STRING "Sanitizers for every target (-fsanitize=...), empty for none")
# libFuzzer targets in tests/fuzz (clang only); every library is built with coverage for them.
option(GBCAM_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
# The Python module `gbcam` (python/, pybind11 from Debian's pybind11-dev).
option(GBCAM_BUILD_PYTHON "Build the Python module gbcam (needs pybind11-dev, python3-numpy)" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(GbcamHelpers)
# Position-independent libraries: the Python module (a shared object) links the static ones.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(GBCAM_SANITIZE)
  # Recover from nothing: a UBSan finding fails the test like an ASan one does.
  add_compile_options(-fsanitize=${GBCAM_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${GBCAM_SANITIZE})
  if(GBCAM_SANITIZE MATCHES "thread")
    # Debian's oneTBB is not built with TSan, which then reports every hand-off as a race: the
    # threaded kernels run on a std::thread stand-in for the TBB calls gbcam makes (see there).
    include_directories(BEFORE ${CMAKE_CURRENT_SOURCE_DIR}/tests/tsan)
    # clang 14's TSan crashes at start-up on IFUNC resolvers (target_clones runs its resolver
    # before the TSan runtime is up: measured, a one-function program segfaults). The TSan build
    # drops the attribute: each function then has its default body (the same source; the AVX2
    # clone is a code-generation variant, and the explicit AVX2 kernels still run).
    add_compile_options("-Dtarget_clones(...)=")
  endif()
endif()
if(GBCAM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GBCAM_FUZZ needs clang (CXX=clang++): libFuzzer is clang's")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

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
add_subdirectory(cam/jobs)
add_subdirectory(render)
add_subdirectory(machines)
add_subdirectory(app)
# Not in the sanitizer and fuzz builds: a sanitized extension cannot load into Debian's python.
set(GBCAM_WITH_PYTHON OFF)
if(GBCAM_BUILD_PYTHON AND NOT GBCAM_SANITIZE AND NOT GBCAM_FUZZ)
  set(GBCAM_WITH_PYTHON ON)
  add_subdirectory(python)
endif()

# The installed CMake package: find_package(gbcam) gives gbcam::<module> (cmake/gbcamConfig.cmake.in).
include(CMakePackageConfigHelpers)
set(GBCAM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/gbcam)
install(EXPORT gbcamTargets NAMESPACE gbcam:: DESTINATION ${GBCAM_CMAKE_DIR})
configure_package_config_file(cmake/gbcamConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/gbcamConfig.cmake
  INSTALL_DESTINATION ${GBCAM_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gbcamConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gbcamConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/gbcamConfigVersion.cmake
  DESTINATION ${GBCAM_CMAKE_DIR})

if(GBCAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GBCAM_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
if(GBCAM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
