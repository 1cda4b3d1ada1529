# A project that uses an installed gbcam the way a user's would: find_package(gbcam) and the
# exported targets. Built and run by the ctest test Consumer.FindPackageClMap (run_consumer.cmake)
# against `cmake --install` of the build into a temporary prefix.
cmake_minimum_required(VERSION 3.25)
project(gbcam_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(gbcam 0.1 CONFIG REQUIRED)
# The names the package promises (ARCHITECTURE.md, README "Using gbcam from C++ and Python").
foreach(t base toolpath gbuf io image csgmesh cam jobs postproc render machines machines_sim)
  if(NOT TARGET gbcam::${t})
    message(FATAL_ERROR "find_package(gbcam) gives no gbcam::${t}")
  endif()
endforeach()

add_executable(gbcam_consumer consumer.cpp)
target_link_libraries(gbcam_consumer PRIVATE gbcam::jobs)
