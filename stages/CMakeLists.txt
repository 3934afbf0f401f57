# OMPL is public: stages/sbic_prm_planner.h declares an ompl::base::Planner (it has to include
# OMPL's headers), so whatever includes it, the tests that drive the planner through OMPL's own
# interfaces among them, needs OMPL's include directories and libraries. The other stage headers
# include no OMPL header (sbic_prm.h keeps it inside sbic_prm*.cpp and sbic_prm_internal.h).
insitu_add_library(insitu_stages ${CMAKE_CURRENT_SOURCE_DIR}
  PUBLIC_DEPS insitu_kernels ${OMPL_LIBRARIES}
  PRIVATE_DEPS Ceres::ceres ${OCTOMAP_LIBRARIES} CGAL::CGAL)
target_include_directories(insitu_stages SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_include_directories(insitu_stages SYSTEM PUBLIC ${OMPL_INCLUDE_DIRS})
