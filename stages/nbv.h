#pragma once
/// @file
/// NbvStage ("nbv"): the modeling next-best view of the paper (Torabi & Gupta 2012, section 3.5,
/// Algorithm 2). Every target patch votes into the dense viewpoint tensor (kernels/view_votes.h)
/// for the viewpoints that see it; the ranked viewpoints that see more than the configured share
/// of the targets (the paper's 15%) are the candidates the path planner walks.
///
/// @stage nbv
///   reads:  targets (TargetSet), map (VoxelGrid), visited_views (VisitedViews)
///   writes: views (ViewCandidates)

#include <span>
#include <string>
#include <vector>

#include "kernels/parallel.h"
#include "kernels/view_votes.h"
#include "schemas/scanner_config.h"
#include "schemas/view_tensor.h"
#include "stages/buffer_keys.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct NbvConfig {
  /// Sphere radii of the viewpoint space, metres; empty: default_sphere_radii_m() of the object
  /// box and the scanner.
  std::vector<double> sphere_radii_m;
  /// The paper's rule: a viewpoint is worth visiting if it sees more than this share of the
  /// targets, in [0, 1).
  double min_fraction = 0.15;
  /// Candidates handed to the path planner, at most, >= 1.
  std::size_t max_candidates = 65536;
  /// Whether unknown voxels occlude (ViewVoteConfig::unknown_occludes).
  bool unknown_occludes = false;
  /// Metres (ViewVoteConfig::occlusion_start_m).
  double occlusion_start_m = 0.04;

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

class NbvStage final : public Stage {
 public:
  /// @throws std::invalid_argument naming the field if config is not valid.
  NbvStage(const ScannerConfig& scanner, const Aabb& object_bbox, NbvConfig config,
           Parallelism parallelism);

  std::string name() const override { return stage_name::kNbv; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kTargets, buffer::kMap, buffer::kVisitedViews);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kViews); }
  void run(BufferStore& buffers) override;
  /// What run() does, on explicit arguments: votes with `targets` against `map`, clears the
  /// viewpoints in `visited` (flat indices), and writes the ranked candidates to `out`.
  void rank(const TargetSet& targets, const VoxelGrid& map, std::span<const std::size_t> visited,
            ViewCandidates* out);

  /// The candidates of the last rank() again, with `min_fraction` in place of the configured
  /// share and at most `max_count` of them in place of max_candidates (the same votes, the
  /// same visited viewpoints left out): out->views is rewritten, out->targets and
  /// out->best_votes are kept.
  void reselect(double min_fraction, std::size_t max_count, ViewCandidates* out) const;

  const ViewSpace& space() const { return space_; }
  const ViewTensor& tensor() const { return tensor_; }
  const ViewVoteStats& last_stats() const { return stats_; }

 private:
  NbvConfig config_;
  ViewSpace space_;
  ViewVoteConfig vote_config_;
  ViewVoter voter_;
  ViewTensor tensor_;
  ViewVoteStats stats_;
};

}  // namespace insitu
