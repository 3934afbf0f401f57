#pragma once
/// @file
/// What a run left open, and why (report.json "open_parts" and "uncovered_parts").
///
/// The targets left at the end are grouped into parts (single linkage: two targets within
/// OpenPartConfig::link_m whose normals face the same way, i.e. are closest to the same one of
/// +-x, +-y, +-z, are in one part: a part is one side of the object, which one view can face),
/// and each part is given the planner's own account of
/// why no view of it was taken: its targets alone are voted for with the 15% rule, their view
/// configurations checked against the final map and the roadmap searched
/// (ScanLoop::views_of()), and the furthest the planner got is the reason:
///  - no_viewpoint: no viewpoint of the view space sees more than 15% of it, unoccluded, in
///    range and within the breakdown angle (it faces the support, or lies in a pocket);
///  - out_of_reach: viewpoints see it, but the arm has no configuration at any of them;
///  - in_collision: every configuration at them meets an occupied voxel (with the margin);
///  - unknown_space: some meet unknown space only, and exploration did not make them free;
///  - unconnected: some are free, but the roadmap does not reach them (it has no path to them,
///    or no node at them: its goal connection did not take them in);
///  - reachable: a free, connected view sees more than 15% of it (reachable_votes of its
///    targets), which the run did not take: the part is too small for the run's 15% rule (a
///    share of all the targets still planned for) and its second tier, its targets were given
///    up (aimed at and not seen), or the run ended for another reason (the modeling stop,
///    --max-scans);
/// and how many of its targets were given up (aimed at, and not seen). A part at least half of
/// whose targets were given up has that as its reason, given_up, whatever the views: views that
/// should have seen them did not (they lie along a contact, or behind what the map does not
/// hold).
///
/// Where the truth is known (the simulator), the observable true surface the model misses is
/// grouped alike, and each group is tied to the nearest open part within
/// OpenPartConfig::near_m, whose reason it takes; a group with no part near it is surface that
/// no target asks for.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/link_groups.h"
#include "schemas/target_set.h"
#include "stages/planning_buffers.h"

namespace insitu {

struct OpenPartConfig {
  double link_m = 0.04;         ///< single-linkage distance of a part's targets, metres, > 0
  std::size_t min_targets = 5;  ///< smaller groups are counted in OpenParts::scattered_targets
  std::size_t max_parts = 10;   ///< the largest parts are diagnosed, the rest only counted
  double near_m = 0.05;         ///< an uncovered group this close to a part's target is its
  /// Uncovered groups smaller than this share of the observable surface are not listed.
  double min_uncovered_share = 0.005;
};

enum class OpenReason : std::uint8_t {
  kNoViewpoint,
  kOutOfReach,
  kInCollision,
  kUnknownSpace,
  kUnconnected,
  kReachable,
  kGivenUp,   ///< at least half of its targets given up
  kNoTarget,  ///< uncovered surface only: no open part lies near it
};
const char* to_string(OpenReason reason);

/// What the planner found for one part's targets (ScanLoop::views_of()).
struct PartViews {
  std::size_t viewpoints = 0;        ///< candidates that clear the 15% rule for the part
  std::uint32_t best_votes = 0;      ///< votes of its best viewpoint, qualifying or not
  std::size_t configurations = 0;    ///< view configurations examined
  std::size_t free = 0, unknown = 0, in_collision = 0;
  std::size_t unconnected = 0;       ///< free ones with a roadmap node but no path to it
  bool reachable = false;            ///< a free, connected view configuration exists
  std::uint32_t reachable_votes = 0; ///< when reachable: its viewpoint's votes (of the part)
  std::string detail;                ///< the path search's sentence
};

/// The reason of the file comment, from what the planner found for a part of `targets` targets
/// of which `given_up` were given up.
OpenReason open_reason(const PartViews& views, std::size_t targets = 0, std::size_t given_up = 0);

struct OpenPart {
  std::vector<std::uint32_t> members;  ///< indices into the run's TargetSet
  std::size_t given_up = 0;            ///< of them, given up after their attempts
  Eigen::Vector3d center_W = Eigen::Vector3d::Zero();  ///< mean position, metres
  Eigen::Vector3d min_W = Eigen::Vector3d::Zero(), max_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();  ///< mean normal, unit (zero if they cancel)
  std::string facing;                  ///< its targets' facing ("+x", ..., "-z")
  OpenReason reason = OpenReason::kReachable;
  PartViews views;
};

struct UncoveredPart {
  std::size_t samples = 0;     ///< uncovered observable samples of the true surface
  double share = 0.0;          ///< of all observable samples
  Eigen::Vector3d center_W = Eigen::Vector3d::Zero();
  std::string facing;          ///< its samples' facing (true normals; "+x", ..., "-z")
  int part = -1;               ///< the open part near it (index into OpenParts::parts), or -1
  OpenReason reason = OpenReason::kNoTarget;
};

struct OpenParts {
  std::vector<OpenPart> parts;        ///< largest first
  std::size_t undiagnosed_parts = 0;  ///< parts beyond max_parts (not diagnosed)
  std::size_t scattered_targets = 0;  ///< targets in groups smaller than min_targets
  std::vector<UncoveredPart> uncovered;
  double compute_ms = 0.0;            ///< the diagnosis's wall time
};

/// Groups the targets into parts (link_groups), keeps those of at least config.min_targets,
/// largest first, and fills each part's statistics; the reasons are left to the caller
/// (OpenPart::views and reason). Counts the rest in scattered_targets.
OpenParts group_targets(const TargetSet& targets, int max_attempts, const OpenPartConfig& config);

/// The uncovered observable surface (p_W, normal_W: 3 x m samples that the model misses;
/// observable: the count of all observable samples), grouped by link_groups(config.link_m) and
/// facing: the groups of at least config.min_uncovered_share of it (at most config.max_parts),
/// each tied to the nearest part of `open` of the same facing within config.near_m of one of its
/// samples. Writes open->uncovered, largest first.
void tie_uncovered(const Eigen::Matrix3Xd& p_W, const Eigen::Matrix3Xd& normal_W,
                   std::size_t observable, const TargetSet& targets,
                   const OpenPartConfig& config, OpenParts* open);

}  // namespace insitu
