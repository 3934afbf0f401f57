#pragma once
/// @file
/// `insitu sim-driver`: the built-in simulator (SimExecutor) behind the external executor
/// protocol (schemas/executor_protocol.schema.json, pipeline/external_executor.h). It is the
/// reference driver: `insitu scan SCENE --executor "insitu sim-driver SCENE --seed S"` sees what
/// `insitu scan SCENE --seed S` sees: the same range images once encoded as 16-bit samples, and
/// the same reported joints and poses up to the degrees-on-the-wire round trip (a last-bit
/// difference at most, as for a recorded dataset).

#include <cstdint>
#include <filesystem>
#include <iosfwd>

namespace insitu {

struct SimDriverOptions {
  std::filesystem::path scene_file;
  std::uint64_t seed = 1;          ///< the SimExecutor's seed (joint noise, range noise)
  std::filesystem::path scan_dir;  ///< where scan PNGs go; empty: a new temporary folder,
                                   ///< removed when the driver returns
};

/// Loads the scene, then answers requests from `in` on `out`, one JSON line each (flushed), until
/// bye or the end of `in`. hello must come first (protocol 1). move runs SimExecutor::move on
/// path_deg; scan runs SimExecutor::scan and writes the image to scan_dir/NNNN.png (NNNN = the
/// index, at least 4 digits; an index taken twice overwrites) with write_range_image() at the
/// dataset's default range_scale_m, answering the PNG's absolute path. The reported joint angles
/// and scanner pose are the SimExecutor's, written with round-trip precision. hello says
/// timed_moves, and relocates when the scene has robot.stations; relocate then runs
/// SimExecutor::relocate on the base and answers the base it reports (the requested one when
/// moved, else where it stood), after which scans report their poses through that base.
///
/// A request that is not JSON, violates its schema definition, has an unknown op, comes before
/// hello, or is relocate without robot.stations (or with a non-unit quaternion) is answered
/// {"ok": false, "error": "..."} (naming the JSON path) and the driver goes on; so is a failure
/// while serving one (e.g. the PNG cannot be written).
/// @return 0 after bye or at the end of `in`; 1 if `out` fails (insitu has gone).
/// @throws InputError for a bad scene file (before anything is read or written), and
///         std::filesystem::filesystem_error if scan_dir cannot be created.
int run_sim_driver(const SimDriverOptions& options, std::istream& in, std::ostream& out);

}  // namespace insitu
