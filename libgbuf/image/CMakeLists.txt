# gbuf::image — G-buffers and pictures to image files through OpenImageIO (private).
gbcam_add_module(NAME gbuf_image ALIAS gbuf::image
  SOURCES src/image_io.cpp
  PUBLIC_DEPS gbuf::gbuf
  PRIVATE_DEPS gbuf::io OpenImageIO::OpenImageIO)
