#include "stages/station_registration.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "kernels/kdtree.h"
#include "kernels/normals.h"

namespace insitu {

namespace {

// One candidate base error of the grid; (ix, iy, iyaw) are its grid indices.
struct Start {
  Pose X_BbBt = Pose::Identity();
  int ix = 0, iy = 0, iyaw = 0;
  double score = 0.0;
};

// A refined start.
struct Candidate {
  RegisterResult icp;  // X_correction_W: the whole correction
  Pose X_BbBt = Pose::Identity();
  bool in_bound = false;
};

Pose base_error(double dx_m, double dy_m, double yaw_rad) {
  Pose E = Pose::Identity();
  E.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  E.translation() = Eigen::Vector3d(dx_m, dy_m, 0.0);
  return E;
}

// Evenly spaced values from -half to +half, at most max_step apart, an even number of steps so
// that 0 (the believed pose) is one of them (one value, 0, if half is 0).
std::vector<double> grid_values(double half, double max_step) {
  int steps = half > 0.0 ? static_cast<int>(std::ceil(2.0 * half / max_step - 1e-9)) : 0;
  steps += steps % 2;
  std::vector<double> values(static_cast<std::size_t>(steps) + 1, 0.0);
  for (int i = 0; i <= steps && steps > 0; ++i)
    values[static_cast<std::size_t>(i)] = -half + 2.0 * half * i / steps;
  return values;
}

std::vector<Start> grid_starts(const StationRegistrationConfig& config) {
  const std::vector<double> offsets = grid_values(config.max_offset_m, config.offset_step_m);
  const std::vector<double> yaws = grid_values(deg_to_rad(config.max_yaw_deg),
                                               deg_to_rad(config.yaw_step_deg));
  std::vector<Start> starts;
  for (std::size_t k = 0; k < yaws.size(); ++k)
    for (std::size_t j = 0; j < offsets.size(); ++j)
      for (std::size_t i = 0; i < offsets.size(); ++i) {
        Start s;
        s.X_BbBt = base_error(offsets[i], offsets[j], yaws[k]);
        s.ix = static_cast<int>(i);
        s.iy = static_cast<int>(j);
        s.iyaw = static_cast<int>(k);
        starts.push_back(s);
      }
  return starts;
}

double yaw_deg_of(const Eigen::Matrix3d& R) { return rad_to_deg(std::atan2(R(1, 0), R(0, 0))); }

double tilt_deg_of(const Eigen::Matrix3d& R) {
  return rad_to_deg(std::acos(std::clamp(R(2, 2), -1.0, 1.0)));
}

bool within_bound(const Pose& X_BbBt, const StationRegistrationConfig& config) {
  const Eigen::Vector3d t = X_BbBt.translation();
  const double max_xy_m = config.max_offset_m + config.slack_m;
  return std::abs(t.x()) <= max_xy_m && std::abs(t.y()) <= max_xy_m &&
         std::abs(t.z()) <= config.slack_m &&
         std::abs(yaw_deg_of(X_BbBt.linear())) <= config.max_yaw_deg + config.slack_deg &&
         tilt_deg_of(X_BbBt.linear()) <= config.slack_deg;
}

Eigen::Matrix3Xf transformed(const Pose& X, const Eigen::Matrix3Xf& p) {
  return (X.linear().cast<float>() * p).colwise() + X.translation().cast<float>();
}

// The source as PointToPlaneRegistration::align samples it (every k-th point, at most
// max_source_points), with normals: the given ones, or PCA ones over the whole source toward
// the viewpoint. align() then uses these points as they are, so the normals are computed once
// rather than once per start.
void sample_source(const Eigen::Matrix3Xf& source_W, const Eigen::Matrix3Xf* normals_W,
                   const Eigen::Vector3d& viewpoint_W, const RegisterConfig& icp_config,
                   Eigen::Matrix3Xf* xyz, Eigen::Matrix3Xf* normals) {
  const auto n_all = static_cast<std::size_t>(source_W.cols());
  const auto max_points = static_cast<std::size_t>(icp_config.max_source_points);
  const std::size_t stride = std::max<std::size_t>(1, (n_all + max_points - 1) / max_points);
  const auto n = static_cast<Eigen::Index>((n_all + stride - 1) / stride);
  const auto at = [stride](Eigen::Index i) { return i * static_cast<Eigen::Index>(stride); };
  xyz->resize(3, n);
  normals->resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i) xyz->col(i) = source_W.col(at(i));
  if (normals_W != nullptr) {
    for (Eigen::Index i = 0; i < n; ++i) normals->col(i) = normals_W->col(at(i));
    return;
  }
  KdTree tree;
  tree.build(n_all, source_W.data());
  std::vector<std::uint8_t> ok(static_cast<std::size_t>(n));
  // A zero normal (ok = 0) is what align() drops.
  pca_normals(tree, static_cast<std::size_t>(n), xyz->data(),
              static_cast<float>(icp_config.source_normal_radius_m), 5,
              viewpoint_W.cast<float>(), normals->data(), ok.data());
}

// Scores every start: the fraction of every k-th source point (at most score_points) with a
// model point within score_radius_m once moved by the start's correction. One task per start
// range, each writing its own starts' scores.
void score_starts(const KdTree& model_tree, const Eigen::Matrix3Xf& xyz, const Pose& X_WB,
                  const StationRegistrationConfig& config, Parallelism parallelism,
                  std::vector<Start>* starts) {
  const auto n_all = static_cast<std::size_t>(xyz.cols());
  const auto max_points = static_cast<std::size_t>(config.score_points);
  const std::size_t stride = std::max<std::size_t>(1, (n_all + max_points - 1) / max_points);
  const std::size_t n = (n_all + stride - 1) / stride;
  const auto radius = static_cast<float>(config.score_radius_m);
  const Pose X_BW = X_WB.inverse();
  parallel_for(starts->size(), parallelism, [&](std::size_t s) {
    Start& start = (*starts)[s];
    const Pose C = X_WB * start.X_BbBt * X_BW;
    const Eigen::Matrix3f R = C.linear().cast<float>();
    const Eigen::Vector3f t = C.translation().cast<float>();
    std::size_t hits = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3f p = R * xyz.col(static_cast<Eigen::Index>(i * stride)) + t;
      std::uint32_t index = 0;
      float d2 = 0.0f;
      if (model_tree.nearest(p.data(), radius, &index, &d2)) ++hits;
    }
    start.score = n > 0 ? static_cast<double>(hits) / static_cast<double>(n) : 0.0;
  });
}

// The best-scored starts (ties to the grid order), skipping any within one grid step on every
// axis of a better kept one.
std::vector<Start> best_starts(std::vector<Start> starts, int count) {
  std::stable_sort(starts.begin(), starts.end(),
                   [](const Start& a, const Start& b) { return a.score > b.score; });
  std::vector<Start> kept;
  for (const Start& s : starts) {
    if (static_cast<int>(kept.size()) >= count) break;
    const bool next_to_kept = std::any_of(kept.begin(), kept.end(), [&](const Start& k) {
      return std::abs(k.ix - s.ix) <= 1 && std::abs(k.iy - s.iy) <= 1 &&
             std::abs(k.iyaw - s.iyaw) <= 1;
    });
    if (!next_to_kept) kept.push_back(s);
  }
  return kept;
}

// ICP may move from any start to any correction within the bound: twice the bound's reach at
// the source's centroid (offsets, plus the yaw acting through the lever arm from the believed
// base's z axis).
RegisterConfig widened(const RegisterConfig& icp_config, const StationRegistrationConfig& config,
                       const Pose& X_WB, const Eigen::Vector3d& centroid_W) {
  const Eigen::Vector3d c_B = X_WB.inverse() * centroid_W;
  const double lever_m = c_B.head<2>().norm();
  const double yaw_rad = deg_to_rad(config.max_yaw_deg + config.slack_deg);
  const double reach_m = std::sqrt(2.0) * (config.max_offset_m + config.slack_m) +
                         2.0 * std::sin(0.5 * yaw_rad) * lever_m + config.slack_m;
  RegisterConfig wide = icp_config;
  wide.max_correction_m = std::max(wide.max_correction_m, 2.0 * reach_m);
  wide.max_correction_deg = std::max(
      wide.max_correction_deg, 2.0 * (config.max_yaw_deg + config.slack_deg) + config.slack_deg);
  return wide;
}

// Ranks converged results: more overlap first, then the smaller RMS.
bool better(const Candidate& a, const Candidate& b) {
  if (a.icp.overlap_fraction != b.icp.overlap_fraction)
    return a.icp.overlap_fraction > b.icp.overlap_fraction;
  return a.icp.rms_m < b.icp.rms_m;
}

bool distinct(const Pose& A, const Pose& B, const Eigen::Vector3d& c_W,
              const StationRegistrationConfig& config) {
  const double moved_m = (A * c_W - B * c_W).norm();
  const double angle_deg =
      rad_to_deg(Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle());
  return moved_m > config.distinct_m || angle_deg > config.distinct_deg;
}

std::string describe(const Candidate& c) {
  const Eigen::Vector3d t = c.X_BbBt.translation();
  std::ostringstream s;
  s.precision(3);
  s << "base error (" << t.x() * 1e3 << ", " << t.y() * 1e3 << ", " << t.z() * 1e3 << ") mm, yaw "
    << yaw_deg_of(c.X_BbBt.linear()) << " deg, tilt " << tilt_deg_of(c.X_BbBt.linear())
    << " deg; overlap " << c.icp.overlap_fraction << ", rms " << c.icp.rms_m * 1e3 << " mm";
  return s.str();
}

// A run that did not converge still ended somewhere: cycling between sets of correspondences,
// or where the geometry leaves a direction free. Rerun with a looser convergence test, twice the
// iterations and no degeneracy test, it ends in a fit the scan may have as well. Such a fit is
// never accepted; it is a witness: one that fits about as well as the best, elsewhere, makes
// the scan ambiguous however the strict runs ended.
RegisterConfig witness_config(const RegisterConfig& strict) {
  RegisterConfig config = strict;
  config.max_iterations = 2 * strict.max_iterations;
  config.cycle_tolerance_m = 10.0 * strict.cycle_tolerance_m;
  config.min_constraint_ratio = 0.0;
  return config;
}

// The ICP runs from the best starts, in the order of their scores: those that converged, the
// witnesses of those that did not (witness_config), how these ended, and the first run's result.
struct Refinements {
  std::vector<Candidate> converged;
  std::vector<Candidate> witnesses;
  std::map<RegisterStatus, int> failed;  // ordered: the detail lists them in a fixed order
  RegisterResult first;
};

// Runs ICP from starting corrections over one sample of the source: the sample moved by a
// start's correction C, the result composed with C. The witnesses' registration is built on
// first use (most searches need none).
class StartRefiner {
 public:
  StartRefiner(const PointSet& model_W, const RegisterConfig& strict, Eigen::Matrix3Xf xyz,
               Eigen::Matrix3Xf normals, const Eigen::Vector3d& viewpoint_W, const Pose& X_WB)
      : model_(model_W), strict_(strict), xyz_(std::move(xyz)), normals_(std::move(normals)),
        viewpoint_W_(viewpoint_W), X_WB_(X_WB), X_BW_(X_WB.inverse()) {
    strict_.set_target(model_W);  // throws for a model without normals
  }

  const KdTree& model_tree() const { return strict_.target_tree(); }
  const Eigen::Matrix3Xf& xyz() const { return xyz_; }

  Refinements refine(const std::vector<Start>& starts, const StationRegistrationConfig& config) {
    Refinements out;
    for (std::size_t i = 0; i < starts.size(); ++i) {
      Candidate candidate = run(strict_, starts[i], config);
      if (i == 0) out.first = candidate.icp;
      if (candidate.icp) {
        out.converged.push_back(std::move(candidate));
        continue;
      }
      const RegisterStatus status = candidate.icp.status;
      ++out.failed[status];
      if (status != RegisterStatus::kNotConverged && status != RegisterStatus::kDegenerate)
        continue;
      if (!witness_) {
        witness_ = std::make_unique<PointToPlaneRegistration>(witness_config(strict_.config()));
        witness_->set_target(model_);
      }
      Candidate witness = run(*witness_, starts[i], config);
      if (witness.icp) out.witnesses.push_back(std::move(witness));
    }
    return out;
  }

 private:
  Candidate run(PointToPlaneRegistration& registration, const Start& start,
                const StationRegistrationConfig& config) {
    const Pose C = X_WB_ * start.X_BbBt * X_BW_;
    const Eigen::Matrix3Xf moved = transformed(C, xyz_);
    const Eigen::Matrix3Xf moved_normals = C.linear().cast<float>() * normals_;
    Candidate candidate;
    candidate.icp = registration.align(moved, &moved_normals, C * viewpoint_W_);
    if (!candidate.icp) return candidate;
    candidate.icp.X_correction_W = candidate.icp.X_correction_W * C;
    candidate.X_BbBt = X_BW_ * candidate.icp.X_correction_W * X_WB_;
    candidate.in_bound = within_bound(candidate.X_BbBt, config);
    return candidate;
  }

  const PointSet& model_;
  PointToPlaneRegistration strict_;
  std::unique_ptr<PointToPlaneRegistration> witness_;
  Eigen::Matrix3Xf xyz_, normals_;
  Eigen::Vector3d viewpoint_W_;
  Pose X_WB_, X_BW_;
};

std::string describe(const std::map<RegisterStatus, int>& failed) {
  std::string s;
  for (const auto& [status, count] : failed)
    s += (s.empty() ? "" : ", ") + std::to_string(count) + " " + to_string(status);
  return s;
}

// Another fit nearly as good as the best and distinct from it, or null.
const Candidate* rival(const Candidate& best, const std::vector<Candidate>& others,
                       const Eigen::Vector3d& centroid_W,
                       const StationRegistrationConfig& config) {
  for (const Candidate& other : others) {
    if (&other == &best) continue;
    if (other.icp.overlap_fraction < best.icp.overlap_fraction - config.ambiguity_overlap_margin)
      continue;
    if (distinct(other.icp.X_correction_W, best.icp.X_correction_W, centroid_W, config))
      return &other;
  }
  return nullptr;
}

// Picks the best of the (non-empty) converged candidates and accepts or refuses it (see the
// header's contract).
void decide(Refinements runs, const Eigen::Vector3d& centroid_W,
            const StationRegistrationConfig& config, StationRegistrationResult* result) {
  std::stable_sort(runs.converged.begin(), runs.converged.end(), better);
  const Candidate& best = runs.converged.front();
  result->icp = best.icp;
  result->X_BbBt = best.X_BbBt;
  result->base_offset_m = best.X_BbBt.translation().norm();
  result->base_yaw_deg = yaw_deg_of(best.X_BbBt.linear());
  result->base_tilt_deg = tilt_deg_of(best.X_BbBt.linear());
  if (!best.in_bound) {
    result->detail = "refused: the best fit lies outside the placement bound: " + describe(best);
    return;
  }
  if (best.icp.overlap_fraction < config.min_overlap_fraction) {
    result->detail = "refused: too little overlap for a new station: " + describe(best);
    return;
  }
  if (best.icp.constraint_ratio < config.min_constraint_ratio) {
    std::ostringstream ratio;
    ratio << best.icp.constraint_ratio;
    result->detail = "refused: what it shares with the model fixes one direction too weakly "
                     "(constraint ratio " + ratio.str() + "): " + describe(best);
    return;
  }
  const Candidate* other = rival(best, runs.converged, centroid_W, config);
  if (other == nullptr) other = rival(best, runs.witnesses, centroid_W, config);
  if (other != nullptr) {
    result->detail =
        "refused: ambiguous: " + describe(best) + " against another fit with " + describe(*other);
    return;
  }
  result->accepted = true;
  result->X_correction_W = best.icp.X_correction_W;
  result->detail = "accepted: " + describe(best);
}

}  // namespace

bool StationRegistrationConfig::is_valid(std::string* error) const {
  auto fail = [error](const char* key, const char* what) {
    if (error != nullptr) *error = std::string(key) + ": " + what;
    return false;
  };
  if (!(max_offset_m >= 0)) return fail("max_offset_m", "must be >= 0");
  if (!(max_yaw_deg >= 0 && max_yaw_deg < 90)) return fail("max_yaw_deg", "must be in [0, 90)");
  if (!(slack_m >= 0)) return fail("slack_m", "must be >= 0");
  if (!(slack_deg >= 0 && slack_deg < 90)) return fail("slack_deg", "must be in [0, 90)");
  if (!(offset_step_m > 0)) return fail("offset_step_m", "must be > 0");
  if (!(yaw_step_deg > 0)) return fail("yaw_step_deg", "must be > 0");
  if (!(score_radius_m > 0)) return fail("score_radius_m", "must be > 0");
  if (score_points < 1) return fail("score_points", "must be >= 1");
  if (refine_starts < 1) return fail("refine_starts", "must be >= 1");
  if (!(min_overlap_fraction >= 0 && min_overlap_fraction <= 1))
    return fail("min_overlap_fraction", "must be in [0, 1]");
  if (!(distinct_m > 0)) return fail("distinct_m", "must be > 0");
  if (!(distinct_deg > 0)) return fail("distinct_deg", "must be > 0");
  if (!(ambiguity_overlap_margin >= 0 && ambiguity_overlap_margin <= 1))
    return fail("ambiguity_overlap_margin", "must be in [0, 1]");
  if (!(min_constraint_ratio >= 0 && min_constraint_ratio <= 1))
    return fail("min_constraint_ratio", "must be in [0, 1]");
  return true;
}

StationRegistrationResult register_station_scan(const PointSet& model_W,
                                                const Eigen::Matrix3Xf& source_W,
                                                const Eigen::Matrix3Xf* source_normals_W,
                                                const Eigen::Vector3d& viewpoint_W,
                                                const Pose& X_WB_believed,
                                                const StationRegistrationConfig& config,
                                                const RegisterConfig& icp_config,
                                                Parallelism parallelism) {
  std::string error;
  if (!config.is_valid(&error)) throw std::invalid_argument("StationRegistrationConfig: " + error);
  if (!icp_config.is_valid(&error)) throw std::invalid_argument("RegisterConfig: " + error);
  if (source_normals_W != nullptr && source_normals_W->cols() != source_W.cols())
    throw std::invalid_argument("register_station_scan: " +
                                std::to_string(source_normals_W->cols()) + " normals for " +
                                std::to_string(source_W.cols()) + " points");
  StationRegistrationResult result;
  if (source_W.cols() == 0 || model_W.empty()) {
    result.detail = "refused: empty source or model";
    return result;
  }
  const Eigen::Vector3d centroid_W = source_W.cast<double>().rowwise().mean();
  const RegisterConfig strict = widened(icp_config, config, X_WB_believed, centroid_W);
  Eigen::Matrix3Xf xyz, normals;
  sample_source(source_W, source_normals_W, viewpoint_W, strict, &xyz, &normals);
  StartRefiner refiner(model_W, strict, std::move(xyz), std::move(normals), viewpoint_W,
                       X_WB_believed);

  std::vector<Start> starts = grid_starts(config);
  result.starts = static_cast<int>(starts.size());
  score_starts(refiner.model_tree(), refiner.xyz(), X_WB_believed, config, parallelism, &starts);
  const std::vector<Start> best = best_starts(std::move(starts), config.refine_starts);
  Refinements runs = refiner.refine(best, config);
  result.refined = static_cast<int>(best.size());
  result.converged = static_cast<int>(std::count_if(
      runs.converged.begin(), runs.converged.end(), [](const Candidate& c) { return c.in_bound; }));
  if (runs.converged.empty()) {
    result.icp = runs.first;
    result.detail = "refused: no ICP run converged from the " + std::to_string(result.refined) +
                    " best starts (" + describe(runs.failed) + ")";
    return result;
  }
  decide(std::move(runs), centroid_W, config, &result);
  return result;
}

}  // namespace insitu
