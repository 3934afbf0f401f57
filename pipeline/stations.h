#pragma once
/// @file
/// Base stations (issue 20 item 2): other places the arm's base may be put (the scene's
/// robot.stations), and how a run judges one before it asks for the cart to be moved there:
/// by what the arm standing there could see of the targets still open, in the map it has.
///
/// A station is judged on the map alone (nothing has been seen from it): the NBV over the
/// targets, then the view configurations of its viewpoints at that base, each checked against
/// the map with the planners' margin. A viewpoint counts first when one of its configurations
/// is free. Where no station has such a viewpoint worth the move, one whose configurations are
/// free or unknown counts: the arm explores there first, as it does at its first station, so
/// what it will reach cannot be promised, but no view known to collide is counted.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "schemas/point_set.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "schemas/scanner_config.h"
#include "schemas/target_set.h"
#include "stages/stage.h"

namespace insitu {

/// What the arm at a station could see of the targets now (ScanLoop::views_from()).
struct StationViews {
  std::size_t targets = 0;         ///< the targets voted for
  std::size_t viewpoints = 0;      ///< candidate viewpoints the NBV ranked
  std::size_t configurations = 0;  ///< their view configurations at the station's base
  std::size_t free = 0, unknown = 0, in_collision = 0;
  std::size_t free_viewpoints = 0;  ///< viewpoints with at least one free configuration
  /// The most targets one viewpoint with a free configuration sees (its votes): the station's
  /// score.
  std::uint32_t best_free_votes = 0;
  /// The same over viewpoints with a free or unknown configuration.
  std::uint32_t best_open_votes = 0;
  /// The arm at its home configuration at that base meets no voxel the map holds occupied
  /// (with the margin): where it is not, the cart is not sent there.
  bool home_clear = true;
};

/// Runs `stages` (Planning::station_search_stages(): the NBV and the view configurations) on
/// `store` with `targets` active and counts what they found.
StationViews station_views(BufferStore& store, const TargetSet& targets,
                           const std::vector<Stage*>& stages);

/// One candidate station as judged (StationChoice::judged), 1-based as in report.json.
struct StationJudgement {
  int station = 0;
  StationViews views;
};

/// The station to move to, among those not used yet whose home is clear: the one whose best
/// free viewpoint sees the most targets, if that is at least `min_votes`; else the one whose
/// best free-or-unknown viewpoint does, on the same bar; else none.
struct StationChoice {
  int station = 0;  ///< 1-based; 0: none
  std::vector<StationJudgement> judged;
  std::string detail;  ///< why this one, or why none
};

/// Picks from `judged` as StationChoice says. Ties go to the lower station number.
StationChoice choose_station(std::vector<StationJudgement> judged, std::uint32_t min_votes);

/// How many points of `model` (every k-th, at most max_points of them) a scanner at X_WS would
/// see, occlusion aside: inside its cone, within its range, facing it within the breakdown
/// angle (the model's normals point outward).
std::size_t model_points_in_view(const PointSet& model, const ScannerConfig& scanner,
                                 const Pose& X_WS, std::size_t max_points = 4000);

/// The configurations a new station's first scans are taken from, at most `count`: home_rad
/// with joints 4 and 5 turned by multiples of 30 degrees within +-wrist_rad (grid points of
/// the region assumed free around home, home_region_configs(), whose wrist links are short),
/// ordered by model_points_in_view() at the base robot.X_WB, each next one's scanner axis at
/// least 20 degrees from those before it: views that see most of what registration matches.
std::vector<JointVector> station_scan_configs(const RobotConfig& robot,
                                              const ScannerConfig& scanner,
                                              const PointSet& model, const JointVector& home_rad,
                                              double wrist_rad, std::size_t count);

}  // namespace insitu
