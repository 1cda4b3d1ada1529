# render: views (G-buffers from any camera) and NPR line drawings (issue 20); the photoreal
# renderer (issue 21) adds its sources to the same target.
gbcam_add_module(NAME gbcam_render ALIAS render::render
  SOURCES
    src/drawings.cpp
    src/iso_segments.cpp
    src/lines.cpp
    src/npr.cpp
    src/view.cpp
  PUBLIC_DEPS gbuf::gbuf
)
