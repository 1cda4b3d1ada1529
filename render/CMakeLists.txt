# render::render — views (G-buffers from any camera) and NPR line drawings (issue 20), the
# photoreal renderer: scene, light clipping, ray-oriented buffers (issue 21).
gbcam_add_module(NAME gbcam_render ALIAS render::render
  SOURCES
    src/drawings.cpp
    src/iso_segments.cpp
    src/lines.cpp
    src/npr.cpp
    src/view.cpp
    src/camera_frame.cpp
    src/cross_scan.cpp
    src/exact_render.cpp
    src/geometry.cpp
    src/image_io.cpp
    src/light_clip.cpp
    src/light_integrals.cpp
    src/preview.cpp
    src/ray_buffer.cpp
    src/renderer.cpp
    src/scene.cpp
    src/scene_io.cpp
  PUBLIC_DEPS gbuf::gbuf gbuf::io gbuf::base
  PRIVATE_DEPS gbuf::csgmesh TBB::tbb OpenImageIO::OpenImageIO tomlplusplus::tomlplusplus)
