# The true world (simulator). Linked by insitu_pipeline only: see the top-level CMakeLists.
insitu_add_library(insitu_sim ${CMAKE_CURRENT_SOURCE_DIR}/sim
  PUBLIC_DEPS insitu_kernels
  PRIVATE_DEPS embree fcl)
insitu_add_library(insitu_pipeline ${CMAKE_CURRENT_SOURCE_DIR}
  PUBLIC_DEPS insitu_stages insitu_sim
  PRIVATE_DEPS CLI11::CLI11)

add_executable(insitu cli/main.cpp)
target_link_libraries(insitu PRIVATE insitu_pipeline CLI11::CLI11)
