# gbuf::base — header-only, std only.
add_library(gbuf_base INTERFACE)
add_library(gbuf::base ALIAS gbuf_base)
target_include_directories(gbuf_base INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/base/include>)
target_compile_features(gbuf_base INTERFACE cxx_std_20)

# gbuf::gbuf — grids, rasters, G-buffers, mesh input, rasterizer, image ops and image I/O.
gbcam_add_module(NAME gbuf ALIAS gbuf::gbuf
  SOURCES
    src/file_io.cpp
    src/image_io.cpp
    src/image_ops.cpp
    src/mesh.cpp
    src/mesh_io.cpp
    src/rasterize.cpp
  PUBLIC_DEPS gbuf::base Eigen3::Eigen
  PRIVATE_DEPS TBB::tbb OpenImageIO::OpenImageIO)
