# The Python module `gbcam` (pybind11): parts, G-buffers, CL maps and verification as NumPy
# arrays, through cam::jobs — the same functions the gbcam command calls. The package is laid out
# in the build tree as python/gbcam/ (PYTHONPATH=build/python), installed under
# GBCAM_PYTHON_INSTALL_DIR.
#
# Debian's python3 (/usr/bin/python3): numpy and pytest are its packages (python3-numpy,
# python3-pytest); a pyenv or venv python first on PATH would lack them.
find_program(GBCAM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT GBCAM_PYTHON3)
  message(FATAL_ERROR "GBCAM_BUILD_PYTHON: /usr/bin/python3 not found (scripts/setup.sh installs it), or -DGBCAM_BUILD_PYTHON=OFF")
endif()
set(Python_EXECUTABLE ${GBCAM_PYTHON3})
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 2.10 CONFIG)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "GBCAM_BUILD_PYTHON: pybind11 not found: install pybind11-dev python3-numpy (scripts/setup.sh), or -DGBCAM_BUILD_PYTHON=OFF")
endif()

# NO_EXTRAS: no link-time optimization of the module (it would only re-optimize the binding
# code, at a compile-time price CI pays on every run).
pybind11_add_module(gbcam_python MODULE NO_EXTRAS src/gbcam_module.cpp)
set(GBCAM_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/gbcam)
set_target_properties(gbcam_python PROPERTIES OUTPUT_NAME _gbcam
  LIBRARY_OUTPUT_DIRECTORY ${GBCAM_PYTHON_PACKAGE_DIR}
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_link_libraries(gbcam_python PRIVATE cam::jobs gbuf::io gbcam_flags)
target_compile_definitions(gbcam_python PRIVATE GBCAM_VERSION="${PROJECT_VERSION}")
# The static libraries' symbols stay inside the module.
target_link_options(gbcam_python PRIVATE -Wl,--exclude-libs,ALL)
configure_file(gbcam/__init__.py ${GBCAM_PYTHON_PACKAGE_DIR}/__init__.py COPYONLY)

# Debian's python3 looks in /usr/local/lib/python3.X/dist-packages: the default prefix's place.
set(GBCAM_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages" CACHE STRING
    "Where `cmake --install` puts the Python package gbcam (relative to the prefix)")
install(TARGETS gbcam_python LIBRARY DESTINATION ${GBCAM_PYTHON_INSTALL_DIR}/gbcam)
install(FILES gbcam/__init__.py DESTINATION ${GBCAM_PYTHON_INSTALL_DIR}/gbcam)
