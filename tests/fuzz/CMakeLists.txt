# libFuzzer targets (clang, GBCAM_FUZZ=ON; scripts/sanitize.sh builds them with ASan + UBSan).
# Each has a committed seed corpus (corpus/<name>) and the inputs that once failed
# (regressions/<name>, kept for ever). ctest runs, per target: every seed and regression once
# (fuzz.<name>.corpus), then a short fresh run (fuzz.<name>.explore) that writes what it finds
# into the build folder, never into the source tree. Longer runs: see README "Developers".
set(GBCAM_FUZZ_SECONDS 5 CACHE STRING "Seconds of fresh fuzzing per target in ctest")

function(gbcam_fuzz name)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN} gbcam_flags)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set(regr ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  set(work ${CMAKE_CURRENT_BINARY_DIR}/work/${name})
  file(MAKE_DIRECTORY ${work} ${regr})
  # -rss_limit_mb: a reader must refuse a header that asks for more than this before allocating.
  set(common -rss_limit_mb=2048 -timeout=20 -print_final_stats=1)
  add_test(NAME fuzz.${name}.corpus COMMAND ${name}_fuzz ${common} -runs=0 ${seeds} ${regr})
  add_test(NAME fuzz.${name}.explore
           COMMAND ${name}_fuzz ${common} -max_total_time=${GBCAM_FUZZ_SECONDS} ${work} ${seeds} ${regr})
  set_tests_properties(fuzz.${name}.corpus fuzz.${name}.explore PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()

include(${CMAKE_CURRENT_SOURCE_DIR}/targets.cmake)
gbcam_each_fuzz_target(gbcam_fuzz)
target_compile_definitions(app_toml_fuzz PRIVATE GBCAM_SAMPLES="${PROJECT_SOURCE_DIR}/samples")
