#pragma once
/// @file
/// Registration of the first scan taken after the arm's base was moved by hand to a new base
/// station. The base lands within a few centimetres and degrees of where it was asked to go, and
/// the scan's reported scanner pose is computed through that believed base pose, so the whole
/// scan is off by the placement error: more than the basin of one ICP run at the object (a yaw
/// error acts on the object through the base-to-object lever arm). The search is bounded by the
/// placement's tolerance rather than global: a grid of candidate base errors over the bound,
/// scored by overlap, refined by point-to-plane ICP (stages/register.h) from the best few, and
/// accepted only when one result is within the bound and no other one nearly as good disagrees.
///
/// For a bound this small the grid replaces a global feature search (FPFH and a
/// sample-consensus alignment; tests/stages/station_registration_test.cpp compares the two): its
/// starts cover the whole bound at a spacing one ICP run bridges, it needs no distinctive
/// features (the chair's boards and the watering can's round body have few), and it is
/// deterministic.

#include <string>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "schemas/point_set.h"
#include "schemas/pose.h"
#include "stages/register.h"

namespace insitu {

/// The bound of a hand-placed base and the search over it. The base error E is a pose of the
/// true base frame in the believed one: a translation in the believed base's floor plane (its x
/// and y) and a yaw about its z axis.
struct StationRegistrationConfig {
  double max_offset_m = 0.05;  ///< per axis, x and y of the believed base frame
  double max_yaw_deg = 5.0;    ///< about the believed base's z axis
  /// Besides the placement, the arm's own pose error (the reported joints' noise): the slack the
  /// bound check allows, and the tilt/height it allows at all.
  double slack_m = 0.01;
  double slack_deg = 1.0;

  /// Grid of starting base errors: offsets from -max_offset_m to +max_offset_m in steps of at
  /// most offset_step_m on x and y, yaws likewise at most yaw_step_deg apart. The worst start is
  /// then half a step off on each axis, which one ICP run recovers (its first gate,
  /// RegisterConfig::max_correspondence_distance_m, must exceed that displacement at the object).
  double offset_step_m = 0.025;
  double yaw_step_deg = 2.5;
  /// Each start is scored by the fraction of score_points source points (every k-th of the
  /// source) with a model point within score_radius_m once moved by it. The radius is about the
  /// displacement at the object of half a grid step, so the start nearest the truth scores well
  /// even when it is not exact; the count keeps the scoring a small part of the cost.
  double score_radius_m = 0.02;
  int score_points = 1000;
  /// ICP runs from this many of the best-scored starts. Starts next to a better kept one (within
  /// one grid step on every axis) are skipped: they lie in its basin and would only repeat it,
  /// while a distinct second basin is what reveals an ambiguous fit.
  int refine_starts = 4;
  /// A result is accepted only when at least this fraction of the source points has a model
  /// correspondence at ICP's final gate (RegisterResult::overlap_fraction): a floor under which
  /// a fit rests on too little of the scan to be trusted. A scan from a new station sees part of
  /// the object the model has not, so the floor stays far below a repeated view's overlap;
  /// wrong fits are caught by the bound and the ambiguity test, not by it.
  double min_overlap_fraction = 0.25;
  /// Ambiguity: another fit that differs from the best by more than distinct_m (at the source's
  /// centroid) or distinct_deg, and whose overlap fraction is within ambiguity_overlap_margin of
  /// the best's, makes the scan ambiguous (a symmetric or repetitive object, or a scan that sees
  /// too little of it): refused. Fits beyond the bound count too (the bound is the placement's
  /// tolerance, not a certainty), and so do those of runs that did not converge, rerun with a
  /// looser convergence test: such a fit is never accepted, but it shows where else the scan
  /// fits. The distinct thresholds are a few times ICP's repeatability from different starts,
  /// the margin a few times the spread of the overlap of runs that end in the same basin.
  double distinct_m = 0.005;
  double distinct_deg = 0.5;
  double ambiguity_overlap_margin = 0.05;
  /// The best fit's RegisterResult::constraint_ratio must be at least this: five times what a
  /// scan at a known base needs (RegisterConfig::min_constraint_ratio). A scan at a known base
  /// keeps its reported pose, off by the arm's noise alone, along a direction the data barely
  /// fix; here the reported pose is off by the placement, so such a direction is left to a fit
  /// that slides along it, to a wrong minimum one basin deep (the chair seen from its side,
  /// where only a few faces fix the slide along the seat's depth).
  double min_constraint_ratio = 0.005;

  /// Returns false and names the offending key in *error if a value is out of range.
  bool is_valid(std::string* error) const;
};

struct StationRegistrationResult {
  bool accepted = false;
  std::string detail;  ///< why refused, or what was found (human-readable)
  /// p_true ≈ X_correction_W * p_reported; identity unless accepted.
  Pose X_correction_W = Pose::Identity();
  /// The best converged ICP refinement's result, accepted or not, its X_correction_W being the
  /// whole correction (ICP's own times its start's); if none converged, the result of the run
  /// from the best-scored start (its status says how it ended).
  RegisterResult icp;
  int starts = 0;     ///< starting corrections tried (scored)
  int refined = 0;    ///< of them, refined by ICP (the best-scored, see refine_starts)
  int converged = 0;  ///< of those, ICP runs that converged within the bound
  /// The base error the best result implies, in the believed base frame Bb: the pose of the true
  /// base Bt, X_BbBt = X_WB_believed^-1 * X_correction_W * X_WB_believed (identity if none).
  Pose X_BbBt = Pose::Identity();
  double base_offset_m = 0.0;  ///< |X_BbBt.translation()|
  double base_yaw_deg = 0.0;   ///< its rotation about Bb's z axis, signed
  double base_tilt_deg = 0.0;  ///< the angle between Bt's and Bb's z axes
  explicit operator bool() const { return accepted; }
};

/// Registers `source_W` (3 x n: the scan's object points through the reported pose) to `model_W`
/// (with normals, unit and outward) when the reported pose is off by an unknown base placement
/// within `config`'s bound about the believed base pose `X_WB_believed`. `source_normals_W`
/// (3 x n, toward the scanner) may be null: normals are then computed as
/// PointToPlaneRegistration does, once, oriented toward `viewpoint_W` (the reported scanner
/// position). `icp_config` is the ICP's; its max_correction_m / max_correction_deg are widened
/// to the bound's reach. `parallelism` bounds the scoring of the starts (the ICP runs its own
/// loops in fixed chunks); the result is the same at any thread count.
/// @throws std::invalid_argument naming the key if a config is not valid, if the model has no
///         normals, or if the normals' size differs from the points'.
StationRegistrationResult register_station_scan(const PointSet& model_W,
                                                const Eigen::Matrix3Xf& source_W,
                                                const Eigen::Matrix3Xf* source_normals_W,
                                                const Eigen::Vector3d& viewpoint_W,
                                                const Pose& X_WB_believed,
                                                const StationRegistrationConfig& config,
                                                const RegisterConfig& icp_config,
                                                Parallelism parallelism = {});

}  // namespace insitu
