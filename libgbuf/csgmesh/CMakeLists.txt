# gbuf::csgmesh — CSG trees to closed meshes with CGAL corefinement. CGAL (header-only, heavy:
# ~50 CPU-s) in one translation unit of its own target, so its -frounding-math and compile cost
# stay here.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL CONFIG REQUIRED)
add_library(gbuf_csgmesh STATIC src/csg_mesh.cpp)
add_library(gbuf::csgmesh ALIAS gbuf_csgmesh)
target_include_directories(gbuf_csgmesh
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# No -Werror here: GCC 12 warns -Wmaybe-uninitialized inside CGAL's own headers.
target_compile_options(gbuf_csgmesh PRIVATE -Wall -Wextra -ffp-contract=off)
target_link_libraries(gbuf_csgmesh PUBLIC gbuf::gbuf PRIVATE CGAL::CGAL)
gbcam_install_module(gbuf_csgmesh csgmesh ${CMAKE_CURRENT_SOURCE_DIR}/include)
