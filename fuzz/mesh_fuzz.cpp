// libFuzzer target: a mesh file through assimp (load_mesh_from_memory), or a point cloud
// (load_ply_points_from_memory). See fuzz/fuzz_inputs.h and the README's "Fuzzing and
// sanitizers". assimp itself is not instrumented (Debian's build): coverage guides the fuzzer
// through insitu's side only, and a fault inside assimp still stops it.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  insitu::fuzz::mesh_input({data, size});
  return 0;
}
