# Include paths. Sources include from the repository root ("kernels/foo.h"), yet no target has the
# root on its include path: that would let every target include every layer's headers, linked or
# not. A layer's headers are reachable only through its own directory in the build tree,
# include_layers/<layer>/, which holds symbolic links named after the layer's paths from the root
# (include_layers/kernels/kernels -> <source>/kernels) and nothing else. Each library puts its
# directory on its PUBLIC include path, so a target sees the headers of exactly the libraries it
# links, directly or through their PUBLIC links, and an upward #include fails to compile with
# "No such file or directory" (tests/layering proves it for each layer).
#
# Links, not copies: the file compiled is the file edited, with no copy step to keep in order.
# make, ninja and ccache stat() and read headers through the link, so they see the source file's
# time and contents and rebuild or hit the cache exactly as with the plain path (ccache's base_dir
# rewrites the -I paths under the build tree like any other). Each build directory (build/,
# build-asan/, build-fuzz/, ...) makes its own links when it is configured; a file system without
# symbolic links stops the configure with CMake's error instead of silently seeing everything.

# insitu_header_dir(VAR NAME PATHS...): makes include_layers/NAME/ in the build tree hold a link at
# each of PATHS (folders or files, relative to the repository root) to the same path in the source
# tree, removes any other link an earlier configure left there, and sets VAR to the directory.
# A layer nested in another layer's folder (pipeline/sim in pipeline/) has a directory of its own,
# and the outer layer lists its headers rather than its folder (pipeline/CMakeLists.txt), so
# neither hands out the other's headers.
function(insitu_header_dir var name)
  set(dir ${PROJECT_BINARY_DIR}/include_layers/${name})
  set(wanted "")
  foreach(path ${ARGN})
    if(NOT EXISTS ${PROJECT_SOURCE_DIR}/${path})
      message(FATAL_ERROR "insitu_header_dir(${name}): ${path} is not in the source tree")
    endif()
    get_filename_component(parent ${dir}/${path} DIRECTORY)
    file(MAKE_DIRECTORY ${parent})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${path} ${dir}/${path} SYMBOLIC)
    list(APPEND wanted ${dir}/${path})
  endforeach()
  # GLOB_RECURSE does not descend into linked folders (policy CMP0009): it lists the links.
  file(GLOB_RECURSE present LIST_DIRECTORIES true ${dir}/*)
  foreach(entry ${present})
    if(IS_SYMLINK ${entry} AND NOT entry IN_LIST wanted)
      file(REMOVE ${entry})  # removes the link, never what it points to
    endif()
  endforeach()
  set(${var} ${dir} PARENT_SCOPE)
endfunction()

# insitu_add_library(NAME DIR [HEADERS PATHS...] [PUBLIC_DEPS ...] [PRIVATE_DEPS ...]): one library
# target per folder, from the .cpp files directly in DIR (CONFIGURE_DEPENDS: a new file is picked
# up by the next build without a manual re-configure). Its headers are included as
# "<DIR from the root>/foo.h" by the targets that link it, and by no other (see above); HEADERS
# lists them instead of the whole folder (paths from the root).
function(insitu_add_library name dir)
  cmake_parse_arguments(ARG "" "" "HEADERS;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(NOT sources)  # a folder whose sources are all headers so far
    set(sources ${CMAKE_CURRENT_BINARY_DIR}/${name}_empty.cpp)
    file(WRITE ${sources} "// no sources yet\n")
  endif()
  add_library(${name} STATIC ${sources})
  if(NOT ARG_HEADERS)
    file(RELATIVE_PATH ARG_HEADERS ${PROJECT_SOURCE_DIR} ${dir})
  endif()
  string(REGEX REPLACE "^insitu_" "" layer ${name})
  insitu_header_dir(header_dir ${layer} ${ARG_HEADERS})
  target_include_directories(${name} PUBLIC ${header_dir})
  target_link_libraries(${name} PUBLIC insitu_options ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(${name} PROPERTIES LINKER_LANGUAGE CXX POSITION_INDEPENDENT_CODE ON)
endfunction()
