#pragma once
/// @file
/// SimExecutor: the built-in Executor — a simulated UR arm moving in the true scene and a
/// simulated range scanner on its wrist.

#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "pipeline/sim/clearance.h"
#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "schemas/scene.h"
#include "stages/executor.h"

namespace insitu {

struct SimExecutorConfig {
  /// Executed paths are checked against the true scene at configurations no farther apart
  /// than this on any joint (contract §4: at most 1 degree).
  double check_step_rad = deg_to_rad(1.0);
};

/// Safety along everything the simulated arm executed, against the true scene.
struct SimSafety {
  int collisions = 0;       ///< checked configurations in contact (the arm stops at the first)
  double min_clearance_m = std::numeric_limits<double>::infinity();
  int checked_configurations = 0;
};

/// The arm's true configuration is exact; what it reports is not: each time the arm comes to
/// rest, the reported joint angles are the true ones plus N(0, joint_noise) per joint, drawn once
/// for that rest (an encoder/calibration error that does not change while the arm stands still).
/// Scans are cast from the TRUE scanner pose; the Scan carries the REPORTED pose.
///
/// A motion is a protective stop at the first interpolated configuration that touches the true
/// scene, or a rejection when a commanded configuration is outside the joint limits (the arm
/// does not move). The random stream is seeded from `seed` alone, and scans use
/// (seed, scan index), so a run is reproducible whatever the thread count.
///
/// Time: the arm moves each segment on the rest-to-rest profile of its rate limits at its speed
/// scale (kernels/joint_trajectory.h), from where it truly is; a protective stop ends the motion
/// at the stop. A scan takes the scanner's scan_time_s.
class SimExecutor final : public Executor {
 public:
  /// Starts at the scene's home configuration. @throws InputError (scene file,
  /// "/robot/home_deg") if home is outside the joint limits or collides with the true scene.
  SimExecutor(const Scene& scene, std::uint64_t seed, SimExecutorConfig config = {});

  /// Stands the arm still at `q_rad` as if it had come to rest there and reported exactly
  /// q_rad (true = reported: the simulator cannot know the error of a report it did not make).
  /// `scans_taken` reseeds the rest-noise stream, so a run resumed from a dataset of that many
  /// scans continues the same way every time. Used by `scan --resume`.
  /// @throws std::invalid_argument if q_rad is outside the joint limits or touches the true
  ///         scene (the message names the joint or says so).
  void place_at(const JointVector& q_rad, int scans_taken);

  JointVector reported_configuration() override { return reported_rad_; }
  MotionResult move(const JointTrajectory& trajectory) override;
  Scan scan(int index) override;
  /// The cart pushed by hand: the base lands at X_WB * E, E a turn about the base's z axis by
  /// U(-e_rad, e_rad) and an offset U(-e_m, e_m) along each of its x and y axes (the scene's
  /// stations.placement_error_*), drawn from a stream of the seed and the number of earlier
  /// relocations; the arm keeps its true configuration and comes to rest again. Reports X_WB
  /// (what the operator meant), and scans from then on report their poses through it. The arm
  /// at its new place is checked against the true scene like every motion: where it would touch
  /// it, the cart is not put there (a collision is counted; the base stays).
  RelocationResult relocate(const Pose& X_WB) override;

  const SimSafety& safety() const { return safety_; }
  const JointVector& true_configuration() const { return true_rad_; }
  const World& world() const { return world_; }
  const TrueClearance& clearance() const { return clearance_; }
  /// The scanner pose in the world at joint angles q (no noise), through the true base.
  Pose scanner_pose(const JointVector& q_rad) const;
  /// Where the base truly stands, and where the executor reports it (the two differ after a
  /// relocation by the placement error).
  const Pose& true_base() const { return scene_.robot.X_WB; }
  const Pose& reported_base() const { return reported_X_WB_; }

 private:
  void come_to_rest();
  bool check(const JointVector& q_rad);

  Scene scene_;
  SimExecutorConfig config_;
  std::uint64_t seed_;
  World world_;
  SimScanner scanner_;
  TrueClearance clearance_;
  std::mt19937_64 rng_;
  JointVector true_rad_{};
  JointVector reported_rad_{};
  SimSafety safety_;
  Pose reported_X_WB_ = Pose::Identity();
  int relocations_ = 0;
};

}  // namespace insitu
