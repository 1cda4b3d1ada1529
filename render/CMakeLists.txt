# render::render — the photoreal renderer (issue 21): scene, light clipping, ray-oriented buffers.
gbcam_add_module(NAME gbcam_render ALIAS render::render
  SOURCES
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
  PUBLIC_DEPS gbuf::gbuf gbuf::base
  PRIVATE_DEPS TBB::tbb OpenImageIO::OpenImageIO tomlplusplus::tomlplusplus)
