#pragma once
/// @file
/// `insitu process`: rebuild the model from a recorded dataset (contract §3, §5), no simulator.

#include <filesystem>

#include "pipeline/report.h"

namespace insitu {

struct ProcessOptions {
  std::filesystem::path dataset_dir;
  std::filesystem::path out_dir;
  int threads = 2;
  bool quiet = false;
  /// Re-estimate every scan's pose with all the others (Perception's refine_poses): a dataset
  /// recorded by `scan --refine-poses` gives the same model only with it.
  bool refine_poses = false;
  /// "boundary" or "paper", as scan's --targets: the targets reported after each scan.
  std::string targets = "boundary";
};

/// Reads and checks the whole dataset first (every PNG), so bad input writes nothing; then runs
/// ingest -> register -> map update -> integrate -> targets over every scan, meshes the model,
/// and writes model.ply, mesh.ply, workspace.bt, report.json and trace.json into out_dir, each
/// atomically. @throws InputError naming the file and the field for a bad dataset (exit 2).
RunReport run_process(const ProcessOptions& options);

}  // namespace insitu
