insitu_add_library(insitu_stages ${CMAKE_CURRENT_SOURCE_DIR}
  PUBLIC_DEPS insitu_kernels
  PRIVATE_DEPS Ceres::ceres ${OCTOMAP_LIBRARIES} CGAL::CGAL ${OMPL_LIBRARIES})
target_include_directories(insitu_stages SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_include_directories(insitu_stages SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
