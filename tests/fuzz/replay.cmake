# The normal build's replay of every fuzz target (tests/CMakeLists.txt includes this when the
# fuzz targets themselves are not built): the target's source with replay_main.cpp for a main(),
# run by ctest on its seed corpus and regressions (fuzz.<name>.replay). Same targets and
# libraries as tests/fuzz/CMakeLists.txt.
set(fuzz_dir ${PROJECT_SOURCE_DIR}/tests/fuzz)
function(gbcam_fuzz_replay name)
  add_executable(${name}_replay ${fuzz_dir}/${name}_fuzz.cpp ${fuzz_dir}/replay_main.cpp)
  target_link_libraries(${name}_replay PRIVATE ${ARGN} gbcam_flags)
  # A target with no failure kept yet has an empty regressions folder, which git does not carry.
  file(MAKE_DIRECTORY ${fuzz_dir}/regressions/${name})
  add_test(NAME fuzz.${name}.replay COMMAND ${name}_replay ${fuzz_dir}/corpus/${name} ${fuzz_dir}/regressions/${name})
  set_tests_properties(fuzz.${name}.replay PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()
include(${fuzz_dir}/targets.cmake)
gbcam_each_fuzz_target(gbcam_fuzz_replay)
target_compile_definitions(app_toml_replay PRIVATE GBCAM_SAMPLES="${PROJECT_SOURCE_DIR}/samples")
