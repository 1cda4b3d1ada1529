# libgbuf: the layers every other module builds on, one target per folder.
#   base/      gbuf::base      header-only, std only: Status, codes, SourceLoc, units, numbers
#   toolpath/  gbuf::toolpath  Toolpath and Program value types (canonical moves, line maps)
#   include/ src/  gbuf::gbuf  core: Grid, Raster, GBuffer, meshes, CSG and volume parts as
#                              values, rasterizers, image operations (morphology, distance
#                              transforms, regions, contours)
#   io/        gbuf::io        readers and writers: files (atomic writes), meshes, CSG, NRRD
#   image/     gbuf::image     image files through OpenImageIO
#   csgmesh/   gbuf::csgmesh   CSG trees to meshes through CGAL (one heavy translation unit)

add_library(gbuf_base INTERFACE)
add_library(gbuf::base ALIAS gbuf_base)
target_include_directories(gbuf_base INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/base/include>)
target_compile_features(gbuf_base INTERFACE cxx_std_20)
gbcam_install_module(gbuf_base base ${CMAKE_CURRENT_SOURCE_DIR}/base/include)

add_subdirectory(toolpath)

gbcam_add_module(NAME gbuf ALIAS gbuf::gbuf
  SOURCES
    src/contours.cpp
    src/csg.cpp
    src/image_ops.cpp
    src/large_alloc.cpp
    src/mesh.cpp
    src/rasterize.cpp
    src/volume.cpp
  PUBLIC_DEPS gbuf::base Eigen3::Eigen
  PRIVATE_DEPS TBB::tbb)

add_subdirectory(io)
add_subdirectory(image)
add_subdirectory(csgmesh)
