# cam::cam — cutters, drop-cutter oracle, inverse offset, strategies, verification.
# The exact inverse offset, one file per phase (the list of phases: src/exact_offset/context.h).
set(GBCAM_EXACT_OFFSET_SOURCES
  src/exact_offset/setup.cpp
  src/exact_offset/regions.cpp
  src/exact_offset/ball.cpp
  src/exact_offset/ball_raster.cpp
  src/exact_offset/general.cpp
  src/exact_offset/lanes.cpp
  src/exact_offset/driver.cpp)
gbcam_add_module(NAME cam ALIAS cam::cam
  SOURCES
    src/arc_fit.cpp
    src/cl_model.cpp
    src/cutter.cpp
    src/cycle_time.cpp
    src/drop_cutter.cpp
    src/envelope.cpp
    ${GBCAM_EXACT_OFFSET_SOURCES}
    src/feed_control.cpp
    src/inverse_offset.cpp
    src/linking.cpp
    src/mesh_sampler.cpp
    src/ops2d.cpp
    src/pass_sampling.cpp
    src/simulate.cpp
    src/strategy_level.cpp
    src/strategy_raster.cpp
    src/strategy_rest.cpp
    src/verify.cpp
  PUBLIC_DEPS gbuf::gbuf gbuf::toolpath
  PRIVATE_DEPS TBB::tbb)
# The exact offset's inner loops take square roots of clamped, non-negative values: without errno
# the compiler can vectorize them (every file of the exact offset, as when it was one).
set_source_files_properties(${GBCAM_EXACT_OFFSET_SOURCES} PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
