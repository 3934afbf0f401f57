#include "stages/multiview_refine.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "kernels/icp.h"
#include "kernels/range_to_points.h"
#include "stages/register.h"

namespace insitu {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

}  // namespace

bool MultiViewConfig::is_valid(std::string* error) const {
  auto fail = [error](const char* key, const char* what) {
    if (error != nullptr) *error = std::string(key) + ": " + what;
    return false;
  };
  if (!(context_margin_m >= 0)) return fail("context_margin_m", "must be >= 0");
  if (min_object_points < 0) return fail("min_object_points", "must be >= 0");
  if (normal_window_px < 1) return fail("normal_window_px", "must be >= 1");
  if (!(normal_radius_m > 0)) return fail("normal_radius_m", "must be > 0");
  if (min_normal_neighbours < 3) return fail("min_normal_neighbours", "must be >= 3");
  if (max_target_points < 6) return fail("max_target_points", "must be >= 6");
  if (max_source_points < 6) return fail("max_source_points", "must be >= 6");
  if (min_view_points < 6) return fail("min_view_points", "must be >= 6");
  if (!(gate_end_m > 0)) return fail("gate_end_m", "must be > 0");
  if (!(gate_start_m >= gate_end_m)) return fail("gate_start_m", "must be >= gate_end_m");
  if (!(gate_shrink > 0 && gate_shrink <= 1)) return fail("gate_shrink", "must be in (0, 1]");
  if (!(max_normal_angle_deg >= 0 && max_normal_angle_deg <= 180))
    return fail("max_normal_angle_deg", "must be in [0, 180]");
  if (!(max_tangential_m >= 0)) return fail("max_tangential_m", "must be >= 0");
  if (min_pair_matches < 1) return fail("min_pair_matches", "must be >= 1");
  if (pair_information_matches < 1) return fail("pair_information_matches", "must be >= 1");
  if (!(huber_m > 0)) return fail("huber_m", "must be > 0");
  if (!(range_sigma_m > 0)) return fail("range_sigma_m", "must be > 0");
  if (max_rounds < 1) return fail("max_rounds", "must be >= 1");
  if (steps_per_round < 1) return fail("steps_per_round", "must be >= 1");
  if (!(convergence_m > 0)) return fail("convergence_m", "must be > 0");
  return true;
}

struct MultiViewRefinement::View {
  int scan_index = 0;
  Pose X_reported = Pose::Identity();
  Pose X = Pose::Identity();  // the current estimate
  Eigen::Matrix3Xf xyz_S, normals_S;   // its points and normals in its scanner frame
  std::vector<std::uint32_t> source;   // the columns that are source points
  KdTree tree;                         // over xyz_S
  Eigen::Vector3f lo_S, hi_S;          // box of xyz_S
  double radius_m = 0.0;               // RMS distance of its points from c
};

struct MultiViewRefinement::Pairs {
  std::vector<std::uint32_t> a, b;  // a: a source point's column in view i, b: its match in j
};

MultiViewRefinement::MultiViewRefinement(const MultiViewConfig& config,
                                         const Eigen::Vector3d& centre_W,
                                         std::optional<PoseSigma> prior, Parallelism parallelism)
    : config_(config), centre_W_(centre_W), parallelism_(parallelism) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("MultiViewConfig: " + error);
  // Per axis: the RMS angle and displacement spread over three axes.
  constexpr double kWeakRotationRad = 5.0 * kPi / 180.0, kWeakTranslationM = 0.05;
  const double rotation = prior && prior->rotation_rad > 0 ? prior->rotation_rad : kWeakRotationRad;
  const double translation = prior && prior->translation_m > 0 ? prior->translation_m : kWeakTranslationM;
  prior_rotation_rad_ = rotation / std::sqrt(3.0);
  prior_translation_m_ = translation / std::sqrt(3.0);
}

MultiViewRefinement::~MultiViewRefinement() = default;

std::size_t MultiViewRefinement::size() const { return views_.size(); }
int MultiViewRefinement::scan_index(std::size_t view) const { return views_.at(view)->scan_index; }
const Pose& MultiViewRefinement::pose(std::size_t view) const { return views_.at(view)->X; }

const Pose* MultiViewRefinement::pose_of_scan(int scan_index) const {
  for (const auto& v : views_)
    if (v->scan_index == scan_index) return &v->X;
  return nullptr;
}

bool MultiViewRefinement::add_view(int scan_index, const Eigen::Matrix3Xf& xyz_S,
                                   const Eigen::Matrix3Xf& normals_S, const Pose& X_reported,
                                   const Pose& X_initial) {
  if (normals_S.cols() != xyz_S.cols())
    throw std::invalid_argument("MultiViewRefinement::add_view: " + std::to_string(normals_S.cols()) +
                                " normals for " + std::to_string(xyz_S.cols()) + " points");
  const auto n = static_cast<std::size_t>(xyz_S.cols());
  if (n < static_cast<std::size_t>(config_.min_view_points)) return false;
  const auto every = [](std::size_t count, int at_most) {
    const auto m = static_cast<std::size_t>(at_most);
    return (count + m - 1) / m;
  };
  auto view = std::make_unique<View>();
  view->scan_index = scan_index;
  view->X_reported = X_reported;
  view->X = X_initial;
  const std::size_t stride = every(n, config_.max_target_points);
  const std::size_t kept = (n + stride - 1) / stride;
  view->xyz_S.resize(3, static_cast<Eigen::Index>(kept));
  view->normals_S.resize(3, static_cast<Eigen::Index>(kept));
  for (std::size_t k = 0; k < kept; ++k) {
    view->xyz_S.col(static_cast<Eigen::Index>(k)) = xyz_S.col(static_cast<Eigen::Index>(k * stride));
    view->normals_S.col(static_cast<Eigen::Index>(k)) = normals_S.col(static_cast<Eigen::Index>(k * stride));
  }
  const std::size_t source_stride = every(kept, config_.max_source_points);
  for (std::size_t i = 0; i < kept; i += source_stride) view->source.push_back(static_cast<std::uint32_t>(i));
  view->tree.build(kept, view->xyz_S.data());
  view->lo_S = view->xyz_S.rowwise().minCoeff();
  view->hi_S = view->xyz_S.rowwise().maxCoeff();
  const Eigen::Matrix3Xd world =
      (X_initial.linear() * view->xyz_S.cast<double>()).colwise() + X_initial.translation();
  view->radius_m = std::sqrt((world.colwise() - centre_W_).colwise().squaredNorm().mean());
  views_.push_back(std::move(view));
  return true;
}

void MultiViewRefinement::pair_views(float gate_m) {
  const std::size_t v = views_.size();
  pairs_.assign(v * v, Pairs{});
  const float min_cos = static_cast<float>(std::cos(config_.max_normal_angle_deg * kPi / 180.0));
  const float gate2 = gate_m * gate_m;
  const float max_tangential2 = static_cast<float>(config_.max_tangential_m * config_.max_tangential_m);
  parallel_for(v, parallelism_, [&](std::size_t i) {
    const View& src = *views_[i];
    for (std::size_t j = 0; j < v; ++j) {
      if (j == i) continue;
      const View& dst = *views_[j];
      const Pose T = dst.X.inverse() * src.X;  // S_i -> S_j
      const Eigen::Matrix3f R = T.linear().cast<float>();
      const Eigen::Vector3f t = T.translation().cast<float>();
      Pairs& out = pairs_[i * v + j];
      for (const std::uint32_t a : src.source) {
        const Eigen::Vector3f y = R * src.xyz_S.col(a) + t;
        if ((y.array() < dst.lo_S.array() - gate_m).any() ||
            (y.array() > dst.hi_S.array() + gate_m).any())
          continue;
        std::uint32_t b = KdTree::kNone;
        float d2 = 0.0f;
        if (!dst.tree.nearest_squared(y.data(), gate2, &b, &d2)) continue;
        const auto nb = dst.normals_S.col(b);
        if ((R * src.normals_S.col(a)).dot(nb) < min_cos) continue;
        if (max_tangential2 > 0.0f) {
          const Eigen::Vector3f d = y - dst.xyz_S.col(b);
          const float along = d.dot(nb);
          if (d.squaredNorm() - along * along > max_tangential2) continue;
        }
        out.a.push_back(a);
        out.b.push_back(b);
      }
      if (out.a.size() < static_cast<std::size_t>(config_.min_pair_matches)) out = Pairs{};
    }
  });
}

double MultiViewRefinement::gauss_newton_step() {
  using Mat12 = Eigen::Matrix<double, 12, 12>;
  using Vec12 = Eigen::Matrix<double, 12, 1>;
  const std::size_t v = views_.size();
  std::vector<Mat12> A(v * v, Mat12::Zero());
  std::vector<Vec12> b(v * v, Vec12::Zero());
  std::vector<double> sum_r2(v, 0.0);
  std::vector<std::size_t> count(v, 0);
  const double inv_var = 1.0 / (config_.range_sigma_m * config_.range_sigma_m);
  const Eigen::Vector3d& c = centre_W_;
  parallel_for(v, parallelism_, [&](std::size_t i) {
    const View& src = *views_[i];
    for (std::size_t j = 0; j < v; ++j) {
      const Pairs& p = pairs_[i * v + j];
      if (p.a.empty()) continue;
      const View& dst = *views_[j];
      Mat12& Aij = A[i * v + j];
      Vec12& bij = b[i * v + j];
      // A pair's matches count as at most pair_information_matches independent ones.
      const double pair_scale = std::min(
          1.0, static_cast<double>(config_.pair_information_matches) / static_cast<double>(p.a.size()));
      for (std::size_t k = 0; k < p.a.size(); ++k) {
        const Eigen::Vector3d x = src.X * src.xyz_S.col(p.a[k]).cast<double>();
        const Eigen::Vector3d y = dst.X * dst.xyz_S.col(p.b[k]).cast<double>();
        const Eigen::Vector3d n = dst.X.linear() * dst.normals_S.col(p.b[k]).cast<double>();
        const Eigen::Vector3d d = x - y;
        const double r = n.dot(d);
        Vec12 J;
        J.segment<3>(0) = (x - c).cross(n);
        J.segment<3>(3) = n;
        J.segment<3>(6) = -(y - c).cross(n) + n.cross(d);
        J.segment<3>(9) = -n;
        const double huber = std::abs(r) <= config_.huber_m ? 1.0 : config_.huber_m / std::abs(r);
        const double w = huber * inv_var * pair_scale;
        Aij.selfadjointView<Eigen::Upper>().rankUpdate(J, w);
        bij += (w * r) * J;
        sum_r2[i] += r * r;
        ++count[i];
      }
      Aij.triangularView<Eigen::StrictlyLower>() = Aij.transpose();
    }
  });

  // Normal equations over views 1..v-1 (view 0 is the frame), summed in view order.
  const auto unknowns = static_cast<Eigen::Index>(6 * (v - 1));
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(unknowns, unknowns);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(unknowns);
  auto index = [](std::size_t view) { return static_cast<Eigen::Index>(6 * (view - 1)); };
  double total_r2 = 0.0;
  std::size_t total = 0;
  for (std::size_t i = 0; i < v; ++i) {
    total_r2 += sum_r2[i];
    total += count[i];
    for (std::size_t j = 0; j < v; ++j) {
      const Mat12& Aij = A[i * v + j];
      const Vec12& bij = b[i * v + j];
      if (pairs_[i * v + j].a.empty()) continue;
      const std::size_t ends[2] = {i, j};
      for (int s = 0; s < 2; ++s) {
        if (ends[s] == 0) continue;
        g.segment<6>(index(ends[s])) += bij.segment<6>(6 * s);
        for (int u = 0; u < 2; ++u) {
          if (ends[u] == 0) continue;
          H.block<6, 6>(index(ends[s]), index(ends[u])) += Aij.block<6, 6>(6 * s, 6 * u);
        }
      }
    }
  }
  // The prior on each view's total correction from its reported pose.
  const double w_rot = 1.0 / (prior_rotation_rad_ * prior_rotation_rad_);
  const double w_tra = 1.0 / (prior_translation_m_ * prior_translation_m_);
  for (std::size_t k = 1; k < v; ++k) {
    const View& view = *views_[k];
    const Pose C = view.X * view.X_reported.inverse();
    const Eigen::Vector3d rot = rotation_vector(C.linear());
    const Eigen::Vector3d disp = C * c - c;
    Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Identity();
    J.block<3, 3>(3, 0) = -skew(disp);
    Eigen::Matrix<double, 6, 1> e;
    e << rot, disp;
    Eigen::Matrix<double, 6, 1> w;
    w << w_rot, w_rot, w_rot, w_tra, w_tra, w_tra;
    H.block<6, 6>(index(k), index(k)) += J.transpose() * w.asDiagonal() * J;
    g.segment<6>(index(k)) += J.transpose() * w.asDiagonal() * e;
  }
  const Eigen::VectorXd xi = H.ldlt().solve(-g);
  double moved = 0.0;
  for (std::size_t k = 1; k < v; ++k) {
    View& view = *views_[k];
    const Eigen::Matrix<double, 6, 1> delta = xi.segment<6>(index(k));
    if (!delta.allFinite()) continue;
    view.X = pose_from_update(delta, c) * view.X;
    moved = std::max(moved, delta.head<3>().norm() * view.radius_m + delta.tail<3>().norm());
  }
  stats_.matches = total;
  stats_.rms_m = total > 0 ? std::sqrt(total_r2 / static_cast<double>(total)) : 0.0;
  return moved;
}

MultiViewStats MultiViewRefinement::refine() {
  stats_ = MultiViewStats{};
  stats_.views = views_.size();
  if (views_.size() < 2) return stats_;
  std::vector<Pose> before;
  for (const auto& view : views_) before.push_back(view->X);
  double gate = config_.gate_start_m;
  for (int round = 0; round < config_.max_rounds; ++round) {
    pair_views(static_cast<float>(gate));
    double moved = 0.0;
    for (int step = 0; step < config_.steps_per_round; ++step) moved += gauss_newton_step();
    stats_.rounds = round + 1;
    if (gate <= config_.gate_end_m && moved < config_.convergence_m) break;
    gate = std::max(config_.gate_end_m, gate * config_.gate_shrink);
  }
  stats_.pairs = static_cast<std::size_t>(
      std::count_if(pairs_.begin(), pairs_.end(), [](const Pairs& p) { return !p.a.empty(); }));
  for (std::size_t k = 0; k < views_.size(); ++k)
    stats_.max_change_m =
        std::max(stats_.max_change_m, pose_change_m(before[k], views_[k]->X, centre_W_, views_[k]->radius_m));
  return stats_;
}

RefineStage::RefineStage(const ScannerConfig& scanner, const MultiViewConfig& config,
                         const Aabb& object_bbox, std::optional<PoseSigma> prior,
                         Parallelism parallelism, RefineStageBuffers buffers)
    : scanner_(scanner),
      config_(config),
      object_bbox_(object_bbox),
      names_(std::move(buffers)),
      refinement_(config, object_bbox.center(), prior, parallelism) {}

void RefineStage::build_view(const Scan& scan) {
  const RangeImage& image = scan.image;
  const int w = image.width, h = image.height;
  const std::size_t n = image.size();
  if (rays_.width() != w || rays_.height() != h) rays_.reset(w, h, scanner_.fov_rad);
  p_S_.resize(n);
  hit_.resize(n);
  range_image_to_scanner_points(image, rays_, p_S_.data(), hit_.data());
  // The returns within context_margin_m of the box (through the reported pose), with a normal.
  const Eigen::Vector3d lo = object_bbox_.min.array() - config_.context_margin_m;
  const Eigen::Vector3d hi = object_bbox_.max.array() + config_.context_margin_m;
  const float radius2 = static_cast<float>(config_.normal_radius_m * config_.normal_radius_m);
  std::size_t count = 0;
  view_xyz_.resize(3, static_cast<Eigen::Index>(n));
  view_normals_.resize(3, static_cast<Eigen::Index>(n));
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * w + col;
      if (!hit_[i]) continue;
      const Eigen::Vector3d p_W = scan.X_WS * p_S_[i].cast<double>();
      if ((p_W.array() < lo.array()).any() || (p_W.array() > hi.array()).any()) continue;
      Eigen::Vector3f normal;
      float offset = 0.0f;
      if (!window_normal(p_S_.data(), hit_.data(), w, h, row, col, config_.normal_window_px, radius2,
                         config_.min_normal_neighbours, &normal, &offset))
        continue;
      view_xyz_.col(static_cast<Eigen::Index>(count)) = p_S_[i] + offset * normal;
      view_normals_.col(static_cast<Eigen::Index>(count)) = normal;
      ++count;
    }
  view_xyz_.conservativeResize(3, static_cast<Eigen::Index>(count));
  view_normals_.conservativeResize(3, static_cast<Eigen::Index>(count));
}

std::vector<std::string> RefineStage::reads() const {
  return buffer_names(names_.scan, names_.scan_points, names_.registration);
}

std::vector<std::string> RefineStage::writes() const {
  return buffer_names(names_.refined, names_.scan_poses);
}

void RefineStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(names_.scan);
  const PointSet& points = buffers.get(names_.scan_points);
  const ScanRegistration& registration = buffers.get(names_.registration);
  ScanRegistration& refined = buffers.get(names_.refined);
  ScanPoses& poses = buffers.get(names_.scan_poses);
  stats_ = MultiViewStats{};
  refined = registration;
  if (!registration.refused() &&
      points.size() >= static_cast<std::size_t>(config_.min_object_points)) {
    build_view(scan);
    if (refinement_.add_view(scan.index, view_xyz_, view_normals_, scan.X_WS, registration.X_WS) &&
        refinement_.size() >= 2) {
      stats_ = refinement_.refine();
      refined.X_WS = *refinement_.pose_of_scan(scan.index);
    }
  }
  poses.scan_index.clear();
  poses.X_WS.clear();
  for (std::size_t k = 0; k < refinement_.size(); ++k) {
    poses.scan_index.push_back(refinement_.scan_index(k));
    poses.X_WS.push_back(refinement_.pose(k));
  }
}

}  // namespace insitu
