# assimp reads the scene meshes (mesh_io.cpp alone includes it); the fuzz build links this
# library too, so assimp is found here rather than beside the pipeline's packages.
find_package(assimp 5 REQUIRED)
insitu_add_library(insitu_schemas ${CMAKE_CURRENT_SOURCE_DIR}
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_DEPS PNG::PNG assimp::assimp)
# The JSON Schema files are compiled in, so validation never depends on the install location.
file(GLOB schema_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.schema.json)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/generated/schemas/embedded_schemas.h)
add_custom_command(OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DOUT=${embedded} "-DFILES=${schema_files}"
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  DEPENDS ${schema_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  COMMENT "Embedding JSON Schema files"
  VERBATIM)  # FILES is a ;-list: unquoted, the shell would split the command at each ';'
add_custom_target(insitu_embedded_schemas DEPENDS ${embedded})
add_dependencies(insitu_schemas insitu_embedded_schemas)
target_include_directories(insitu_schemas PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)
