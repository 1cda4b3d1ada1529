# Shared build settings and the one function every module uses.

# Flags every gbcam target compiles with. -ffp-contract=off: no silent FMA; the exact
# predicates and the error bounds assume each operation rounds once (FMA only where written).
add_library(gbcam_flags INTERFACE)
target_compile_options(gbcam_flags INTERFACE -Wall -Wextra -ffp-contract=off)
# GCC 12 reports -Wrestrict on "literal" + std::string at -O2 (GCC PR105329, a false positive in
# libstdc++'s own code): off for that compiler only, so STRICT builds stay meaningful.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
   AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(gbcam_flags INTERFACE -Wno-restrict)
endif()
if(GBCAM_STRICT AND PROJECT_IS_TOP_LEVEL)
  target_compile_options(gbcam_flags INTERFACE -Werror)
endif()
if(GBCAM_DEBUG_CHECKS)
  target_compile_definitions(gbcam_flags INTERFACE GBUF_DEBUG_CHECKS=1)
endif()

# gbcam_add_module(NAME <target> ALIAS <ns::name> SOURCES ... PUBLIC_DEPS ... PRIVATE_DEPS ...)
# Public headers live in <dir>/include, private ones in <dir>/src.
function(gbcam_add_module)
  cmake_parse_arguments(M "" "NAME;ALIAS" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${M_NAME} STATIC ${M_SOURCES})
  add_library(${M_ALIAS} ALIAS ${M_NAME})
  target_include_directories(${M_NAME}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(${M_NAME} PUBLIC ${M_PUBLIC_DEPS} PRIVATE gbcam_flags ${M_PRIVATE_DEPS})
endfunction()

# Debian's OpenImageIO config lists /usr/include/opencv4, which exists only with
# libopencv-core-dev; CMake refuses a missing include directory, so drop the ones that are absent.
function(gbcam_fix_openimageio_includes)
  foreach(t OpenImageIO::OpenImageIO OpenImageIO::OpenImageIO_Util)
    if(TARGET ${t})
      get_target_property(dirs ${t} INTERFACE_INCLUDE_DIRECTORIES)
      if(dirs)
        set(kept "")
        foreach(d ${dirs})
          if(EXISTS "${d}")
            list(APPEND kept "${d}")
          endif()
        endforeach()
        set_target_properties(${t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${kept}")
      endif()
    endif()
  endforeach()
endfunction()
