# gbuf::base — header-only, std only.
add_library(gbuf_base INTERFACE)
add_library(gbuf::base ALIAS gbuf_base)
target_include_directories(gbuf_base INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/base/include>)
target_compile_features(gbuf_base INTERFACE cxx_std_20)

# gbuf::gbuf — grids, rasters, G-buffers, mesh input, rasterizer, image ops and image I/O.
gbcam_add_module(NAME gbuf ALIAS gbuf::gbuf
  SOURCES
    src/csg.cpp
    src/csg_io.cpp
    src/file_io.cpp
    src/image_io.cpp
    src/image_ops.cpp
    src/large_alloc.cpp
    src/mesh.cpp
    src/mesh_io.cpp
    src/rasterize.cpp
    src/volume.cpp
  PUBLIC_DEPS gbuf::base Eigen3::Eigen
  PRIVATE_DEPS TBB::tbb OpenImageIO::OpenImageIO tomlplusplus::tomlplusplus ZLIB::ZLIB)

# The CSG-to-mesh unit: CGAL (header-only, heavy: ~50 CPU-s) in one translation unit of its own
# target, so its -frounding-math and compile cost stay there.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL CONFIG REQUIRED)
add_library(gbuf_csgmesh STATIC src/csg_mesh.cpp)
target_include_directories(gbuf_csgmesh PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src)
# No -Werror here: GCC 12 warns -Wmaybe-uninitialized inside CGAL's own headers.
target_compile_options(gbuf_csgmesh PRIVATE -Wall -Wextra -ffp-contract=off)
target_link_libraries(gbuf_csgmesh PRIVATE gbuf::base Eigen3::Eigen CGAL::CGAL gbuf)
target_link_libraries(gbuf PRIVATE gbuf_csgmesh)
