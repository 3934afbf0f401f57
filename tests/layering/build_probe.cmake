# cmake -DBUILD_DIR=DIR -DSOURCE_DIR=DIR -DTARGET=NAME -DHEADER=PATH -DEXPECT=builds|not_found
#       -P build_probe.cmake
# Builds TARGET (a probe including HEADER, tests/layering/CMakeLists.txt) in the build tree
# BUILD_DIR and fails unless the outcome is EXPECT: `builds`, or `not_found`, a failed build whose
# output says the compiler found no HEADER (GCC's and Clang's wording). Any other failure, say a
# probe that stopped compiling for a reason of its own, fails the test with the build's output.
if(NOT EXISTS ${SOURCE_DIR}/${HEADER})
  message(FATAL_ERROR "${HEADER} is not in the source tree, so this case proves nothing: "
    "name an existing header in tests/layering/CMakeLists.txt")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BUILD_DIR} --target ${TARGET}
  RESULT_VARIABLE status OUTPUT_VARIABLE output ERROR_VARIABLE output)
string(REGEX REPLACE "([.+])" "\\\\\\1" header_re "${HEADER}")
if(EXPECT STREQUAL "builds")
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "${TARGET} includes ${HEADER}, which its layer may include, "
      "and did not build:\n${output}")
  endif()
  message(STATUS "${TARGET}: ${HEADER} compiles, as it should")
elseif(EXPECT STREQUAL "not_found")
  if(status EQUAL 0)
    message(FATAL_ERROR "${TARGET} includes ${HEADER} from a layer it does not link, and it "
      "built: its include path shows headers of layers it does not link")
  endif()
  if(NOT output MATCHES "${header_re}: No such file or directory|'${header_re}' file not found")
    message(FATAL_ERROR "${TARGET} failed to build, but not because ${HEADER} was not "
      "found:\n${output}")
  endif()
  message(STATUS "${TARGET}: ${HEADER} is not found, as required")
else()
  message(FATAL_ERROR "EXPECT must be builds or not_found, not '${EXPECT}'")
endif()
