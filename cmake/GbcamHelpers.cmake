# Shared build settings and the one function every module uses.

# Flags every gbcam target compiles with. -ffp-contract=off: no silent FMA; the exact
# predicates and the error bounds assume each operation rounds once (FMA only where written).
add_library(gbcam_flags INTERFACE)
target_compile_options(gbcam_flags INTERFACE -Wall -Wextra -ffp-contract=off)
# Every library is position-independent (CMAKE_POSITION_INDEPENDENT_CODE, top-level
# CMakeLists.txt) so the Python module can link them; without interposition GCC inlines and
# clones within a unit as it does without -fPIC (the libraries are static: nothing interposes).
target_compile_options(gbcam_flags INTERFACE -fno-semantic-interposition)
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

# gbcam_add_module(NAME <target> ALIAS <ns::name> SOURCES ... PUBLIC_DEPS ... PRIVATE_DEPS ...
#                  [EXPORT_NAME <name>] [INTERNAL])
# Public headers live in <dir>/include, private ones in <dir>/src. Unless INTERNAL, the library
# and its headers are installed and exported as gbcam::<EXPORT_NAME> (default: the part of ALIAS
# after "::"), which is also an alias in the build tree (cmake/gbcamConfig.cmake.in).
function(gbcam_add_module)
  cmake_parse_arguments(M "INTERNAL" "NAME;ALIAS;EXPORT_NAME" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${M_NAME} STATIC ${M_SOURCES})
  add_library(${M_ALIAS} ALIAS ${M_NAME})
  target_include_directories(${M_NAME}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  # gbcam_flags only while building: a static library's private links are exported (as
  # $<LINK_ONLY:...>), and the warning flags are nobody else's business.
  target_link_libraries(${M_NAME} PUBLIC ${M_PUBLIC_DEPS} PRIVATE $<BUILD_INTERFACE:gbcam_flags> ${M_PRIVATE_DEPS})
  if(NOT M_INTERNAL)
    if(NOT M_EXPORT_NAME)
      string(REGEX REPLACE "^.*::" "" M_EXPORT_NAME "${M_ALIAS}")
    endif()
    gbcam_install_module(${M_NAME} ${M_EXPORT_NAME} ${CMAKE_CURRENT_SOURCE_DIR}/include)
  endif()
endfunction()

# Installs <target> (and the headers under <include_dir>, when it exists) into the gbcamTargets
# export set as gbcam::<export_name>, and gives the build tree the same alias.
function(gbcam_install_module target export_name include_dir)
  include(GNUInstallDirs)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  if(NOT TARGET gbcam::${export_name})
    add_library(gbcam::${export_name} ALIAS ${target})
  endif()
  target_include_directories(${target} INTERFACE $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  install(TARGETS ${target} EXPORT gbcamTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  if(EXISTS ${include_dir})
    install(DIRECTORY ${include_dir}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
  endif()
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
