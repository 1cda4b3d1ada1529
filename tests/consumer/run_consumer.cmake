# ctest Consumer.FindPackageClMap: installs the build into a temporary prefix, configures and
# builds tests/consumer against it with find_package(gbcam), runs it, and imports the installed
# Python package. Variables: BUILD_DIR, SOURCE_DIR (tests/consumer), WORK_DIR, CXX, LAUNCHER,
# PYTHON (empty: no Python module built).
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "consumer: ${what} failed (${rc}):\n${out}\n${err}")
  endif()
  message(STATUS "consumer: ${what}: ok")
  set(step_out "${out}" PARENT_SCOPE)
endfunction()

step("cmake --install into ${prefix}" ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f lib/cmake/gbcam/gbcamConfig.cmake lib/cmake/gbcam/gbcamTargets.cmake bin/gbcam include/jobs/cl_map.h)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "consumer: the install lacks ${f}")
  endif()
endforeach()
set(launcher "")
if(LAUNCHER)
  set(launcher "-DCMAKE_CXX_COMPILER_LAUNCHER=${LAUNCHER}")
endif()
# Only the prefix: the consumer must find gbcam there, not in the build tree.
step("configure the consumer" ${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/build" -DCMAKE_BUILD_TYPE=Release
     "-DCMAKE_PREFIX_PATH=${prefix}" "-DCMAKE_CXX_COMPILER=${CXX}" ${launcher})
step("build the consumer" ${CMAKE_COMMAND} --build "${WORK_DIR}/build")
step("run the consumer" "${WORK_DIR}/build/gbcam_consumer")
message(STATUS "${step_out}")
step("the installed gbcam --version" "${prefix}/bin/gbcam" --version)
if(PYTHON)
  file(GLOB_RECURSE inits "${prefix}/__init__.py")
  list(FILTER inits INCLUDE REGEX "/gbcam/__init__\\.py$")
  if(NOT inits)
    message(FATAL_ERROR "consumer: the install lacks the Python package gbcam")
  endif()
  list(GET inits 0 init)
  get_filename_component(pkg "${init}" DIRECTORY)
  get_filename_component(site "${pkg}" DIRECTORY)
  step("import the installed Python package" ${CMAKE_COMMAND} -E env "PYTHONPATH=${site}" "${PYTHON}" -c
       "import gbcam, sys; assert gbcam.__file__.startswith(sys.argv[1]), gbcam.__file__; print(gbcam.__version__)" "${site}")
endif()
