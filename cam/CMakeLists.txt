# cam::cam — cutters, drop-cutter oracle, inverse offset, strategies, verification.
gbcam_add_module(NAME cam ALIAS cam::cam
  SOURCES
    src/arc_fit.cpp
    src/cl_model.cpp
    src/cutter.cpp
    src/cycle_time.cpp
    src/drop_cutter.cpp
    src/envelope.cpp
    src/exact_offset.cpp
    src/feed_control.cpp
    src/inverse_offset.cpp
    src/linking.cpp
    src/mesh_sampler.cpp
    src/pass_sampling.cpp
    src/raster_finish.cpp
    src/simulate.cpp
    src/strategy_level.cpp
    src/strategy_raster.cpp
    src/strategy_rest.cpp
    src/verify.cpp
  PUBLIC_DEPS gbuf::gbuf gbuf::toolpath
  PRIVATE_DEPS TBB::tbb)
# The exact offset's inner loops take square roots of clamped, non-negative values: without errno
# the compiler can vectorize them.
set_source_files_properties(src/exact_offset.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
