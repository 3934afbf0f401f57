# One Google Benchmark program per *_bench.cpp; each compares a kernel with its peer in one run.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE insitu_pipeline insitu_test_support benchmark::benchmark
    insitu_octomap_peer insitu_pcl_peer)
  target_compile_definitions(${name} PRIVATE INSITU_DATASETS_DIR="${INSITU_DATASETS_DIR}")
endforeach()
# tsdf_bench runs its peer, bench/tsdf_open3d_peer.py, from the source tree.
target_compile_definitions(tsdf_bench PRIVATE INSITU_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
