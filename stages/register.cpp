#include "stages/register.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <ceres/autodiff_cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <Eigen/Eigenvalues>

#include "kernels/normals.h"
#include "kernels/parallel.h"
#include "schemas/scan.h"
#include "stages/station_registration.h"

namespace insitu {

namespace {

// r = n · (Q p + t - q) with p, q relative to the centre c of the refinement (conditioning).
// Holds a pointer to the shared correspondence array so the cost functions can be built once
// and reused from call to call.
struct PointToPlaneCost {
  const std::vector<double>* data;  // 9 doubles per correspondence: p, q, n
  std::size_t i;

  template <class T>
  bool operator()(const T* quat_xyzw, const T* t, T* residual) const {
    const double* d = data->data() + 9 * i;
    const Eigen::Map<const Eigen::Quaternion<T>> q(quat_xyzw);
    const Eigen::Matrix<T, 3, 1> p = q * Eigen::Matrix<T, 3, 1>(T(d[0]), T(d[1]), T(d[2]));
    residual[0] = d[6] * (p[0] + t[0] - d[3]) + d[7] * (p[1] + t[1] - d[4]) +
                  d[8] * (p[2] + t[2] - d[5]);
    return true;
  }
};
using PointToPlaneAutoDiff = ceres::AutoDiffCostFunction<PointToPlaneCost, 1, 4, 3>;

struct Step {
  Eigen::Matrix<double, 6, 1> delta = Eigen::Matrix<double, 6, 1>::Zero();
  double constraint_ratio = 0.0;  // smallest / largest eigenvalue of the scaled system
};

// Solves JtWJ δ = -JtWr with the rotation scaled to metres at radius L, dropping directions
// whose eigenvalue is below kTruncation of the largest (numerical safety only; degeneracy is
// judged by the caller from the ratio).
Step solve_step(const PointToPlaneSystem& sys, double radius_m) {
  constexpr double kTruncation = 1e-9;
  Eigen::Matrix<double, 6, 1> scale;
  scale << 1.0 / radius_m, 1.0 / radius_m, 1.0 / radius_m, 1.0, 1.0, 1.0;
  const Eigen::Matrix<double, 6, 6> H = scale.asDiagonal() * sys.JtWJ * scale.asDiagonal();
  const Eigen::Matrix<double, 6, 1> g = scale.asDiagonal() * sys.JtWr;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(H);
  const auto& lambda = es.eigenvalues();  // ascending
  Step step;
  const double lambda_max = lambda[5];
  if (!(lambda_max > 0.0)) return step;
  step.constraint_ratio = std::max(lambda[0], 0.0) / lambda_max;
  Eigen::Matrix<double, 6, 1> y = Eigen::Matrix<double, 6, 1>::Zero();
  for (int k = 0; k < 6; ++k) {
    if (lambda[k] <= kTruncation * lambda_max) continue;
    const auto u = es.eigenvectors().col(k);
    y -= (u.dot(g) / lambda[k]) * u;
  }
  step.delta = scale.asDiagonal() * y;
  return step;
}

}  // namespace

bool RegisterConfig::is_valid(std::string* error) const {
  auto fail = [error](const char* key, const char* what) {
    if (error != nullptr) *error = std::string(key) + ": " + what;
    return false;
  };
  if (!(max_correspondence_distance_m > 0)) return fail("max_correspondence_distance_m", "must be > 0");
  if (!(min_correspondence_distance_m > 0 &&
        min_correspondence_distance_m <= max_correspondence_distance_m))
    return fail("min_correspondence_distance_m", "must be in (0, max_correspondence_distance_m]");
  if (!(gate_shrink > 0 && gate_shrink <= 1)) return fail("gate_shrink", "must be in (0, 1]");
  if (!(max_normal_angle_deg >= 0 && max_normal_angle_deg <= 180))
    return fail("max_normal_angle_deg", "must be in [0, 180]");
  if (!(max_tangential_distance_m >= 0))
    return fail("max_tangential_distance_m", "must be >= 0");
  if (!(target_smoothing_radius_m >= 0))
    return fail("target_smoothing_radius_m", "must be >= 0");
  if (max_iterations < 1) return fail("max_iterations", "must be >= 1");
  if (!(convergence_m > 0)) return fail("convergence_m", "must be > 0");
  if (!(cycle_tolerance_m >= convergence_m))
    return fail("cycle_tolerance_m", "must be >= convergence_m");
  if (!(min_overlap_fraction >= 0 && min_overlap_fraction <= 1))
    return fail("min_overlap_fraction", "must be in [0, 1]");
  if (max_source_points < 6) return fail("max_source_points", "must be >= 6");
  if (!(source_normal_radius_m > 0)) return fail("source_normal_radius_m", "must be > 0");
  if (!(robust_loss_scale_m > 0)) return fail("robust_loss_scale_m", "must be > 0");
  if (ceres_max_iterations < 0) return fail("ceres_max_iterations", "must be >= 0");
  if (!(min_constraint_ratio >= 0 && min_constraint_ratio < 1))
    return fail("min_constraint_ratio", "must be in [0, 1)");
  if (!(max_correction_m > 0)) return fail("max_correction_m", "must be > 0");
  if (!(max_correction_deg > 0)) return fail("max_correction_deg", "must be > 0");
  return true;
}

const char* to_string(RegisterStatus status) {
  switch (status) {
    case RegisterStatus::kConverged: return "converged";
    case RegisterStatus::kTooLittleOverlap: return "too_little_overlap";
    case RegisterStatus::kNotConverged: return "not_converged";
    case RegisterStatus::kImplausible: return "implausible";
    case RegisterStatus::kDegenerate: return "degenerate";
    case RegisterStatus::kRefused: return "refused";
  }
  return "unknown";
}

struct PointToPlaneRegistration::Refinement {
  std::vector<double> data;  // 9 doubles per correspondence, see PointToPlaneCost
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;  // costs[i] reads data[9i..]
  std::unique_ptr<ceres::LossFunction> loss;
  ceres::EigenQuaternionManifold quaternion_manifold;
};

PointToPlaneRegistration::PointToPlaneRegistration(const RegisterConfig& config)
    : config_(config), refinement_(std::make_unique<Refinement>()) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("RegisterConfig: " + error);
  if (config_.robust_loss == RobustLoss::kHuber)
    refinement_->loss = std::make_unique<ceres::HuberLoss>(config_.robust_loss_scale_m);
  else
    refinement_->loss = std::make_unique<ceres::CauchyLoss>(config_.robust_loss_scale_m);
}

PointToPlaneRegistration::~PointToPlaneRegistration() = default;

void PointToPlaneRegistration::set_target(const PointSet& model_W) {
  if (!model_W.has_normals())
    throw std::invalid_argument("PointToPlaneRegistration::set_target: the model has no normals");
  set_target(model_W.xyz(), model_W.normals());
}

void PointToPlaneRegistration::set_target(const Eigen::Matrix3Xf& xyz_W,
                                          const Eigen::Matrix3Xf& normals_W) {
  if (normals_W.cols() != xyz_W.cols())
    throw std::invalid_argument("PointToPlaneRegistration::set_target: " +
                                std::to_string(normals_W.cols()) + " normals for " +
                                std::to_string(xyz_W.cols()) + " points");
  target_xyz_ = xyz_W;
  target_normals_ = normals_W;
  const auto m = static_cast<std::size_t>(target_xyz_.cols());
  tree_.build(m, target_xyz_.data());
  if (config_.target_smoothing_radius_m > 0.0 && m > 0) {
    // Each point moves only along its own normal (its tangential position is kept), by the
    // mean normal offset of its like-facing neighbours: one independent write per point.
    smoothed_xyz_.resize(3, target_xyz_.cols());
    const auto radius = static_cast<float>(config_.target_smoothing_radius_m);
    parallel_for(m, Parallelism{}, [&](std::size_t i) {
      const auto col = static_cast<Eigen::Index>(i);
      const Eigen::Vector3f q = target_xyz_.col(col);
      const Eigen::Vector3f nq = target_normals_.col(col);
      double sum = 0.0;
      int count = 0;
      tree_.for_each_in_radius(q.data(), radius, [&](std::uint32_t j, float, float x, float y, float z) {
        if (target_normals_.col(static_cast<Eigen::Index>(j)).dot(nq) < 0.8f) return;
        sum += static_cast<double>(nq.dot(Eigen::Vector3f(x, y, z) - q));
        ++count;
      });
      smoothed_xyz_.col(col) = count > 0 ? Eigen::Vector3f(q + static_cast<float>(sum / count) * nq) : q;
    });
    target_xyz_.swap(smoothed_xyz_);
    tree_.build(m, target_xyz_.data());
  }
}

RegisterResult PointToPlaneRegistration::align(const Eigen::Matrix3Xf& source_W,
                                               const Eigen::Matrix3Xf* source_normals_W,
                                               const Eigen::Vector3d& viewpoint_W) {
  if (source_normals_W != nullptr && source_normals_W->cols() != source_W.cols())
    throw std::invalid_argument("PointToPlaneRegistration::align: " +
                                std::to_string(source_normals_W->cols()) + " normals for " +
                                std::to_string(source_W.cols()) + " points");
  RegisterResult result;
  const auto n_all = static_cast<std::size_t>(source_W.cols());
  if (n_all == 0 || tree_.empty()) return result;  // kTooLittleOverlap

  // Subsample every k-th point; drop points without a usable normal.
  const auto max_points = static_cast<std::size_t>(config_.max_source_points);
  const std::size_t stride = (n_all + max_points - 1) / max_points;
  const std::size_t n_sub = (n_all + stride - 1) / stride;
  sub_xyz_.resize(3, static_cast<Eigen::Index>(n_sub));
  sub_normals_.resize(3, static_cast<Eigen::Index>(n_sub));
  for (std::size_t i = 0; i < n_sub; ++i)
    sub_xyz_.col(static_cast<Eigen::Index>(i)) = source_W.col(static_cast<Eigen::Index>(i * stride));
  normal_ok_.resize(n_sub);
  if (source_normals_W != nullptr) {
    for (std::size_t i = 0; i < n_sub; ++i) {
      const auto col = source_normals_W->col(static_cast<Eigen::Index>(i * stride));
      sub_normals_.col(static_cast<Eigen::Index>(i)) = col;
      normal_ok_[i] = col.squaredNorm() > 0.25f ? 1 : 0;
    }
  } else {
    source_tree_.build(n_all, source_W.data());
    pca_normals(source_tree_, n_sub, sub_xyz_.data(),
                static_cast<float>(config_.source_normal_radius_m), 5, viewpoint_W.cast<float>(),
                sub_normals_.data(), normal_ok_.data());
  }
  std::size_t n = 0;
  for (std::size_t i = 0; i < n_sub; ++i) {
    if (!normal_ok_[i]) continue;
    sub_xyz_.col(static_cast<Eigen::Index>(n)) = sub_xyz_.col(static_cast<Eigen::Index>(i));
    sub_normals_.col(static_cast<Eigen::Index>(n)) = sub_normals_.col(static_cast<Eigen::Index>(i));
    ++n;
  }
  result.source_points = n;
  if (n < 6) return result;  // kTooLittleOverlap

  const Eigen::Vector3d centroid =
      sub_xyz_.leftCols(static_cast<Eigen::Index>(n)).cast<double>().rowwise().mean();
  const double radius_m = std::max(
      1e-3, std::sqrt((sub_xyz_.leftCols(static_cast<Eigen::Index>(n)).cast<double>().colwise() -
                       centroid).colwise().squaredNorm().mean()));
  const auto min_inliers = static_cast<std::size_t>(
      std::max(6.0, std::ceil(config_.min_overlap_fraction * static_cast<double>(n))));
  const float min_normal_cos = static_cast<float>(std::cos(deg_to_rad(config_.max_normal_angle_deg)));
  matches_.assign(n, KdTree::kNone);  // also the hints of the next search: see point_to_plane_system

  // Gauss–Newton with a shrinking gate.
  Pose X = Pose::Identity();
  double gate_m = config_.max_correspondence_distance_m;
  bool converged = false;
  constexpr int kStallIterations = 3;
  double best_moved_m = std::numeric_limits<double>::infinity();
  int stalled = 0;
  PointToPlaneSystem sys;
  for (int it = 0; it < config_.max_iterations; ++it) {
    const Eigen::Vector3d c = X * centroid;
    CorrespondenceGate gate;
    gate.max_distance_m = static_cast<float>(gate_m);
    gate.min_normal_cos = min_normal_cos;
    gate.huber_scale_m = std::max(config_.robust_loss_scale_m, 0.25 * gate_m);
    if (gate_m <= config_.min_correspondence_distance_m)
      gate.max_tangential_m = config_.max_tangential_distance_m;
    point_to_plane_system(tree_, target_xyz_.data(), target_normals_.data(), n, sub_xyz_.data(),
                          sub_normals_.data(), X, c, gate, &sys, matches_.data(), matches_.data());
    result.iterations = it + 1;
    if (sys.inliers < min_inliers) {
      result.inliers = sys.inliers;
      result.overlap_fraction = static_cast<double>(sys.inliers) / static_cast<double>(n);
      result.status = RegisterStatus::kTooLittleOverlap;
      return result;
    }
    const Step step = solve_step(sys, radius_m);
    X = pose_from_update(step.delta, c) * X;
    const double moved_m = step.delta.head<3>().norm() * radius_m + step.delta.tail<3>().norm();
    if (gate_m <= config_.min_correspondence_distance_m) {
      if (moved_m < config_.convergence_m) {
        converged = true;
        break;
      }
      // Switching correspondences can make the steps cycle just above convergence_m: once
      // the smallest step has not shrunk for kStallIterations, a small one is converged.
      if (moved_m < best_moved_m) {
        best_moved_m = moved_m;
        stalled = 0;
      } else if (++stalled >= kStallIterations && best_moved_m < config_.cycle_tolerance_m) {
        converged = true;
        break;
      }
    }
    gate_m = std::max(config_.min_correspondence_distance_m, gate_m * config_.gate_shrink);
  }

  // The final correspondences, their statistics and the constraint of the geometry.
  CorrespondenceGate gate;
  gate.max_distance_m = static_cast<float>(config_.min_correspondence_distance_m);
  gate.min_normal_cos = min_normal_cos;
  gate.huber_scale_m = config_.robust_loss_scale_m;
  gate.max_tangential_m = config_.max_tangential_distance_m;
  Eigen::Vector3d c = X * centroid;
  point_to_plane_system(tree_, target_xyz_.data(), target_normals_.data(), n, sub_xyz_.data(),
                        sub_normals_.data(), X, c, gate, &sys, matches_.data(), matches_.data());
  result.inliers = sys.inliers;
  result.overlap_fraction = static_cast<double>(sys.inliers) / static_cast<double>(n);
  result.rms_m = sys.inliers > 0 ? std::sqrt(sys.sum_r2_m2 / static_cast<double>(sys.inliers)) : 0.0;
  result.constraint_ratio = solve_step(sys, radius_m).constraint_ratio;
  if (sys.inliers < min_inliers) {
    result.status = RegisterStatus::kTooLittleOverlap;
    return result;
  }
  if (result.constraint_ratio < config_.min_constraint_ratio) {
    result.status = RegisterStatus::kDegenerate;
    return result;
  }
  if (!converged) {
    result.status = RegisterStatus::kNotConverged;
    return result;
  }

  // Ceres refinement over the final correspondences: robust loss, pose on SE(3) as a unit
  // quaternion (EigenQuaternionManifold) and a translation, about the centre c.
  if (config_.ceres_max_iterations > 0) {
    Refinement& ref = *refinement_;
    ref.data.resize(9 * sys.inliers);
    const Eigen::Matrix3d R = X.linear();
    const Eigen::Vector3d t = X.translation();
    std::size_t k = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (matches_[i] == KdTree::kNone) continue;
      const Eigen::Vector3d p = R * sub_xyz_.col(static_cast<Eigen::Index>(i)).cast<double>() + t - c;
      const Eigen::Vector3d q = target_xyz_.col(matches_[i]).cast<double>() - c;
      const Eigen::Vector3d nq = target_normals_.col(matches_[i]).cast<double>();
      double* d = ref.data.data() + 9 * k++;
      for (int a = 0; a < 3; ++a) { d[a] = p[a]; d[3 + a] = q[a]; d[6 + a] = nq[a]; }
    }
    while (ref.costs.size() < k)
      ref.costs.push_back(std::make_unique<PointToPlaneAutoDiff>(
          new PointToPlaneCost{&ref.data, ref.costs.size()}));
    double quat_xyzw[4] = {0.0, 0.0, 0.0, 1.0};
    double translation[3] = {0.0, 0.0, 0.0};
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.disable_all_safety_checks = true;
    ceres::Problem problem(problem_options);
    problem.AddParameterBlock(quat_xyzw, 4, &ref.quaternion_manifold);
    problem.AddParameterBlock(translation, 3);
    for (std::size_t i = 0; i < k; ++i)
      problem.AddResidualBlock(ref.costs[i].get(), ref.loss.get(), quat_xyzw, translation);
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    options.max_num_iterations = config_.ceres_max_iterations;
    options.num_threads = 1;  // deterministic: one thread sums the cost in one order
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    options.function_tolerance = 1e-12;
    options.gradient_tolerance = 1e-14;
    options.parameter_tolerance = 1e-12;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    result.ceres_iterations = static_cast<int>(summary.iterations.size()) - 1;
    if (summary.IsSolutionUsable()) {
      Pose delta = Pose::Identity();
      delta.linear() = Eigen::Quaterniond(quat_xyzw[3], quat_xyzw[0], quat_xyzw[1], quat_xyzw[2])
                           .normalized().toRotationMatrix();
      delta.translation() = Eigen::Vector3d(translation[0], translation[1], translation[2]);
      // p ↦ c + δ(X p - c)
      X = Eigen::Translation3d(c) * delta * Eigen::Translation3d(-c) * X;
      c = X * centroid;
      point_to_plane_system(tree_, target_xyz_.data(), target_normals_.data(), n, sub_xyz_.data(),
                            sub_normals_.data(), X, c, gate, &sys, matches_.data(),
                            matches_.data());
      result.inliers = sys.inliers;
      result.overlap_fraction = static_cast<double>(sys.inliers) / static_cast<double>(n);
      result.rms_m = sys.inliers > 0 ? std::sqrt(sys.sum_r2_m2 / static_cast<double>(sys.inliers)) : 0.0;
    }
  }

  // A plausible correction only: the displacement at the centroid and the rotation angle.
  const double moved_m = (X * centroid - centroid).norm();
  const double angle_deg = rad_to_deg(Eigen::AngleAxisd(X.linear()).angle());
  if (moved_m > config_.max_correction_m || angle_deg > config_.max_correction_deg) {
    result.status = RegisterStatus::kImplausible;
    return result;
  }
  result.status = RegisterStatus::kConverged;
  result.X_correction_W = X;
  return result;
}

RegisterStage::RegisterStage(const RegisterConfig& config, RegisterStageBuffers buffers,
                             Parallelism parallelism)
    : names_(std::move(buffers)), registration_(config), parallelism_(parallelism) {}

std::vector<std::string> RegisterStage::reads() const {
  return buffer_names(names_.scan, names_.scan_points, names_.model);
}

std::vector<std::string> RegisterStage::writes() const {
  return buffer_names(names_.registration, names_.registered_points);
}

void RegisterStage::place_station_scan(const Scan& scan, const PointSet& points,
                                       const PointSet& model, ScanRegistration* out) {
  const BasePlacement& placed = *scan.placement;
  StationSearch& search = out->station.emplace();
  if (model.empty()) {
    // Nothing to register to: the scan cannot be placed in the model's frame.
    out->result.status = RegisterStatus::kRefused;
    search.detail = "the model is empty";
    return;
  }
  // The station's earlier scans that were refused share this one's placement error: their
  // points join the search (one rigid cloud), so a second view can fix what the first left
  // free.
  if (placed.station != station_pending_) {
    station_pending_ = placed.station;
    station_xyz_.resize(3, 0);
    station_normals_.resize(3, 0);
    station_normals_ok_ = true;
  }
  const Eigen::Index before = station_xyz_.cols();
  station_xyz_.conservativeResize(3, before + points.xyz().cols());
  station_xyz_.rightCols(points.xyz().cols()) = points.xyz();
  station_normals_ok_ = station_normals_ok_ && points.has_normals();
  if (station_normals_ok_) {
    station_normals_.conservativeResize(3, before + points.normals().cols());
    station_normals_.rightCols(points.normals().cols()) = points.normals();
  }
  StationRegistrationConfig config;
  config.max_offset_m = placed.error_m;
  config.max_yaw_deg = rad_to_deg(placed.error_rad);
  const StationRegistrationResult found = register_station_scan(
      model, station_xyz_, station_normals_ok_ ? &station_normals_ : nullptr,
      scan.X_WS.translation(), placed.X_WB, config, registration_.config(), parallelism_);
  if (found.accepted) station_pending_ = 0;

  out->result = found.icp;
  search.accepted = found.accepted;
  search.detail = found.detail;
  search.starts = found.starts;
  search.converged = found.converged;
  search.base_offset_m = found.base_offset_m;
  search.base_yaw_rad = deg_to_rad(found.base_yaw_deg);
  if (found.accepted) {
    out->result.status = RegisterStatus::kConverged;
    out->result.X_correction_W = found.X_correction_W;
  } else {
    out->result.status = RegisterStatus::kRefused;
    out->result.X_correction_W = Pose::Identity();
  }
}

void RegisterStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(names_.scan);
  const PointSet& points = buffers.get(names_.scan_points);
  const PointSet& model = buffers.get(names_.model);
  ScanRegistration& out = buffers.get(names_.registration);
  PointSet& moved = buffers.get(names_.registered_points);

  out.result = RegisterResult{};
  out.station.reset();
  if (scan.placement) {
    place_station_scan(scan, points, model, &out);
  } else if (!model.empty()) {
    registration_.set_target(model);
    out.result = registration_.align(points.xyz(), points.has_normals() ? &points.normals() : nullptr,
                                     scan.X_WS.translation());
  }
  const Pose& X = out.result.X_correction_W;  // identity unless converged
  out.X_WS = X * scan.X_WS;
  moved = points;
  if (out.refused()) moved = PointSet(0, points.has_normals());
  const Eigen::Matrix3f R = X.linear().cast<float>();
  const Eigen::Vector3f t = X.translation().cast<float>();
  moved.mutable_xyz() = (R * moved.xyz()).colwise() + t;
  if (moved.has_normals()) moved.mutable_normals() = R * moved.normals();
}

}  // namespace insitu
