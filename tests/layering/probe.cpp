// The layering tests' probe (tests/layering/CMakeLists.txt): a translation unit that includes
// the one header INSITU_LAYERING_HEADER names, compiled by a target that links one layer.
#include INSITU_LAYERING_HEADER
