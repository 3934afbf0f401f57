#pragma once
/// @file
/// Registration of a new scan's points to the current model: point-to-plane ICP (Gauss–Newton
/// on a kd-tree's nearest neighbours, with a shrinking correspondence gate), then a Ceres
/// refinement with a robust loss over the pose on SE(3) (quaternion on
/// ceres::EigenQuaternionManifold + translation).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/icp.h"
#include "kernels/kdtree.h"
#include "kernels/parallel.h"
#include "schemas/point_set.h"
#include "schemas/pose.h"
#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

enum class RobustLoss { kHuber, kCauchy };

/// Defaults suit 256x256 scans (a few mm between points at ~1 m) with 1 mm noise and reported
/// scanner poses off by up to 2 cm and 3 degrees (about 7 cm at the object).
struct RegisterConfig {
  /// Correspondence gate of the first iteration; it shrinks by `gate_shrink` each iteration
  /// down to `min_correspondence_distance_m`. Must exceed the largest expected displacement.
  double max_correspondence_distance_m = 0.10;
  double min_correspondence_distance_m = 0.008;
  double gate_shrink = 0.75;
  /// Correspondences whose normals differ by more than this are rejected (source normals
  /// oriented toward the scanner, model normals outward).
  double max_normal_angle_deg = 45.0;
  /// The target's points are moved along their normals onto the plane through the mean of
  /// their neighbours within this radius (those whose normals agree within 37 degrees), which
  /// averages out the model's range noise: a noisy target otherwise puts its noise into every
  /// residual, and along weakly constrained directions (a mug's rotation about its axis, fixed
  /// by the handle alone) that dominates the error. 0 disables.
  double target_smoothing_radius_m = 0.003;
  /// Once the gate is at its minimum, correspondences whose source point projects onto the
  /// target's tangent plane farther than this from the target point are rejected (see
  /// CorrespondenceGate::max_tangential_m); 0 disables.
  double max_tangential_distance_m = 0.0025;
  int max_iterations = 40;
  /// Converged when the gate is at its minimum and a step moves no point of the source by more
  /// than this (rotation times the source's radius, plus translation). Nearest-neighbour
  /// correspondences switch discretely, so steps of a few um can cycle: do not go much lower.
  double convergence_m = 2e-5;
  /// Also converged when, at the minimum gate, the smallest step so far is below this and has
  /// not shrunk for three iterations (the steps cycle as correspondences switch).
  double cycle_tolerance_m = 5e-5;
  /// Below this fraction of the (subsampled) source points with a correspondence at the final
  /// gate, the result is kTooLittleOverlap.
  double min_overlap_fraction = 0.15;
  /// The source is subsampled to at most this many points (every k-th point).
  int max_source_points = 6000;
  /// Radius of the PCA normals computed for the source when it comes without normals.
  double source_normal_radius_m = 0.02;
  /// Robust loss of the Ceres refinement (and the IRLS weights of the Gauss–Newton steps).
  RobustLoss robust_loss = RobustLoss::kHuber;
  double robust_loss_scale_m = 0.002;
  int ceres_max_iterations = 10;
  /// Degenerate geometry: the smallest eigenvalue of the scaled 6x6 normal equations (rotation
  /// in metres at the source radius) below this fraction of the largest. Measured: a single
  /// plane ~2e-4; views of the bundled scenes 0.003 (mug) to 0.14 (watering can).
  double min_constraint_ratio = 0.001;
  /// A correction larger than this is not trusted: kImplausible. Perception narrows both to
  /// what the robot's reported-pose uncertainty allows, where it is known.
  double max_correction_m = 0.15;
  double max_correction_deg = 10.0;

  /// Returns false and names the offending key in *error if a value is out of range.
  bool is_valid(std::string* error) const;
};

enum class RegisterStatus {
  kConverged,         ///< X_correction_W holds the correction
  kTooLittleOverlap,  ///< too few correspondences: pose kept (identity correction)
  kNotConverged,      ///< no convergence in max_iterations: kept
  kImplausible,       ///< a correction beyond max_correction_m / max_correction_deg: kept
  kDegenerate,        ///< the geometry does not constrain all six degrees of freedom: kept
  /// The first scan at a new base station that the search over the cart's placement could
  /// not place (stages/station_registration.h): the scan is not integrated, nor mapped.
  kRefused,
};

const char* to_string(RegisterStatus status);

struct RegisterResult {
  RegisterStatus status = RegisterStatus::kTooLittleOverlap;
  /// The correction in the world: p_W(true) ≈ X_correction_W * p_W(reported), so the corrected
  /// scanner pose is X_correction_W * X_WS. Identity unless kConverged.
  Pose X_correction_W = Pose::Identity();
  std::size_t source_points = 0;  ///< source points used (after subsampling)
  std::size_t inliers = 0;        ///< correspondences at the final gate
  double overlap_fraction = 0.0;  ///< inliers / source_points
  double rms_m = 0.0;             ///< RMS point-to-plane residual of the inliers at the end
  int iterations = 0;             ///< Gauss–Newton iterations run
  int ceres_iterations = 0;       ///< Ceres iterations run (0 when skipped)
  double constraint_ratio = 0.0;  ///< see RegisterConfig::min_constraint_ratio
  explicit operator bool() const { return status == RegisterStatus::kConverged; }
};

/// Point-to-plane registration against one target (model) at a time. Owns its kd-tree and
/// scratch buffers and reuses them from call to call. Not thread-safe (one instance per thread);
/// it runs its own loops in parallel.
class PointToPlaneRegistration {
 public:
  /// @throws std::invalid_argument naming the key if `config` is not valid.
  explicit PointToPlaneRegistration(const RegisterConfig& config = {});
  ~PointToPlaneRegistration();
  PointToPlaneRegistration(const PointToPlaneRegistration&) = delete;
  PointToPlaneRegistration& operator=(const PointToPlaneRegistration&) = delete;

  const RegisterConfig& config() const { return config_; }

  /// Sets the target: `model_W` must have normals (unit, oriented outward); its points are
  /// copied, smoothed along their normals (target_smoothing_radius_m) and a kd-tree is built
  /// over them. @throws std::invalid_argument without normals.
  void set_target(const PointSet& model_W);
  /// Same from bare columns (3 x m each).
  void set_target(const Eigen::Matrix3Xf& xyz_W, const Eigen::Matrix3Xf& normals_W);
  const KdTree& target_tree() const { return tree_; }

  /// Registers `source_W` (3 x n: the new scan's points in the world through the reported
  /// scanner pose) to the target. `source_normals_W` (3 x n, oriented toward the scanner) may
  /// be null: normals are then computed (PCA, source_normal_radius_m) for the subsampled
  /// points, oriented toward `viewpoint_W` (the reported scanner position).
  /// @throws std::invalid_argument if the normals' size differs from the points'.
  RegisterResult align(const Eigen::Matrix3Xf& source_W, const Eigen::Matrix3Xf* source_normals_W,
                       const Eigen::Vector3d& viewpoint_W);

 private:
  struct Refinement;  // the Ceres problem's scratch (Ceres stays inside register.cpp)

  RegisterConfig config_;
  KdTree tree_;
  Eigen::Matrix3Xf target_xyz_, target_normals_;
  Eigen::Matrix3Xf smoothed_xyz_;  // scratch of set_target
  // Scratch, reused between calls.
  Eigen::Matrix3Xf sub_xyz_, sub_normals_;
  KdTree source_tree_;
  std::vector<std::uint8_t> normal_ok_;
  std::vector<std::uint32_t> matches_;
  std::unique_ptr<Refinement> refinement_;
};

/// The buffers RegisterStage reads and writes (names configurable for the pipeline's wiring).
struct RegisterStageBuffers {
  BufferKey<Scan> scan = buffer::kScan;  ///< for the reported X_WS (read)
  /// The scan's object points in W through the reported X_WS (read).
  BufferKey<PointSet> scan_points = buffer::kScanPoints;
  BufferKey<PointSet> model = buffer::kModel;  ///< with normals, W (read)
  BufferKey<ScanRegistration> registration = buffer::kRegistration;  ///< written
  /// scan_points moved by the correction (written).
  BufferKey<PointSet> registered_points = buffer::kRegisteredPoints;
};

/// What the search over a new station's placement found (stages/station_registration.h).
struct StationSearch {
  bool accepted = false;
  std::string detail;         ///< what was found, or why it was refused
  int starts = 0;             ///< starting corrections tried
  int converged = 0;          ///< of them, refinements that converged within the bound
  double base_offset_m = 0;   ///< the base's placement error found, in its floor plane
  double base_yaw_rad = 0;    ///< and about its vertical axis
};

/// What RegisterStage writes: the result and the scanner pose to use from now on.
struct ScanRegistration {
  RegisterResult result;
  Pose X_WS = Pose::Identity();  ///< X_correction_W * reported X_WS (the reported pose if not converged)
  /// The scan must not reach the map, the model or the targets.
  bool refused() const { return result.status == RegisterStatus::kRefused; }
  /// Set for a scan with a Scan::placement (the first at a new base station).
  std::optional<StationSearch> station;
};

/// Stage "register": aligns the new scan's object points to the model before they are
/// integrated and before the map is updated with the scan's pose. The first scan at a new base
/// station (Scan::placement) is placed by register_station_scan() instead, over the cart's
/// placement bound; a scan it cannot place is refused (ScanRegistration::refused()). The next
/// scan of the same station is placed with the refused ones' points beside its own (they share
/// the base's placement error), until one is accepted.
///   reads:  buffers.scan (Scan), buffers.scan_points (PointSet, W), buffers.model (PointSet, W,
///           with normals; an empty model gives kTooLittleOverlap)
///   writes: buffers.registration (ScanRegistration), buffers.registered_points (PointSet)
/// Rebuilds the model's kd-tree each run (the model changes between scans).
class RegisterStage : public Stage {
 public:
  /// `parallelism`: the station search's (register_station_scan()).
  explicit RegisterStage(const RegisterConfig& config = {}, RegisterStageBuffers buffers = {},
                         Parallelism parallelism = {});
  std::string name() const override { return stage_name::kRegister; }
  std::vector<std::string> reads() const override;
  std::vector<std::string> writes() const override;
  void run(BufferStore& buffers) override;

 private:
  void place_station_scan(const Scan& scan, const PointSet& points, const PointSet& model,
                          ScanRegistration* out);

  RegisterStageBuffers names_;
  PointToPlaneRegistration registration_;
  Parallelism parallelism_;
  // The points (and normals) of the scans of station station_pending_ so far, all refused.
  int station_pending_ = 0;
  Eigen::Matrix3Xf station_xyz_, station_normals_;
  bool station_normals_ok_ = true;
};

}  // namespace insitu
