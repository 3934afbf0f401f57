#include "stages/integrate.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "kernels/range_to_points.h"
#include "schemas/range_image.h"
#include "stages/register.h"

namespace insitu {

bool IntegrateConfig::is_valid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(spacing_m > 0.0) || !std::isfinite(spacing_m)) return fail("spacing_m must be > 0");
  if (normal_window_px < 1) return fail("normal_window_px must be >= 1");
  if (!(normal_radius_m > 0.0)) return fail("normal_radius_m must be > 0");
  if (min_normal_neighbours < 3) return fail("min_normal_neighbours must be >= 3");
  if (!(reintegrate_threshold_m > 0.0)) return fail("reintegrate_threshold_m must be > 0");
  return true;
}

IntegrateStage::IntegrateStage(const ScannerConfig& scanner, const Aabb& object_bbox,
                               IntegrateConfig config, Parallelism parallelism,
                               IntegrateStageBuffers buffers)
    : scanner_(scanner),
      object_bbox_(object_bbox),
      config_(config),
      parallelism_(parallelism),
      names_(std::move(buffers)),
      cells_(config.spacing_m) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("IntegrateConfig: " + error);
}

std::vector<std::string> IntegrateStage::reads() const {
  std::vector<std::string> r = buffer_names(names_.scan);
  if (!names_.registration.empty()) r.push_back(std::string(names_.registration.name));
  if (!names_.scan_poses.empty()) r.push_back(std::string(names_.scan_poses.name));
  r.push_back(std::string(names_.model.name));
  return r;
}

std::vector<std::string> IntegrateStage::writes() const { return buffer_names(names_.model); }

void IntegrateStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(names_.scan);
  const Pose X_WS = names_.registration.empty()
                        ? scan.X_WS
                        : buffers.get(names_.registration).X_WS;
  PointSet& model = buffers.get(names_.model);
  reintegrated_ = false;
  if (!names_.registration.empty() && buffers.get(names_.registration).refused()) return;
  if (names_.scan_poses.empty()) {
    integrate(scan.image, X_WS, model);
    return;
  }
  reintegrate_if_moved(buffers.get(names_.scan_poses), model);
  integrate(scan.image, X_WS, model);
  if (stats_.inside_bbox > 0) kept_.push_back(Integrated{scan.index, scan.image, X_WS});
}

void IntegrateStage::reintegrate_if_moved(const ScanPoses& poses, PointSet& model) {
  const Eigen::Vector3d c = object_bbox_.center();
  const double half_diagonal_m = 0.5 * object_bbox_.size().norm();
  const auto moved = [&](const Integrated& scan) {
    const Pose* now = poses.find(scan.scan_index);
    return now != nullptr &&
           pose_change_m(scan.X_WS, *now, c, half_diagonal_m) > config_.reintegrate_threshold_m;
  };
  if (std::none_of(kept_.begin(), kept_.end(), moved)) return;
  model = PointSet();
  for (Integrated& scan : kept_) {
    if (const Pose* now = poses.find(scan.scan_index)) scan.X_WS = *now;
    integrate(scan.image, scan.X_WS, model);
  }
  reintegrated_ = true;
}

void IntegrateStage::reindex(const PointSet& model) {
  hash_.clear(model.size());
  const Eigen::Matrix3Xf& xyz = model.xyz();
  for (std::size_t i = 0; i < model.size(); ++i)
    hash_.set(CellIndex::key(cells_.cell_of(xyz.col(static_cast<Eigen::Index>(i)).data())),
              static_cast<std::uint32_t>(i));
  last_integration_.assign(model.size(), -1);
  indexed_size_ = model.size();
}


void IntegrateStage::integrate(const RangeImage& image, const Pose& X_WS, PointSet& model) {
  const int w = scanner_.width;
  const int h = scanner_.height;
  if (image.width != w || image.height != h || image.range_m.size() != static_cast<std::size_t>(w) * h) {
    std::ostringstream message;
    message << "IntegrateStage: the range image is " << image.width << " x " << image.height
            << " with " << image.range_m.size() << " ranges, the scanner " << w << " x " << h;
    throw std::invalid_argument(message.str());
  }
  model.enable_normals();
  model.enable_counts();
  if (model.size() != indexed_size_ || last_integration_.size() != model.size()) reindex(model);
  ++integration_;
  stats_ = {};

  const std::size_t n = image.size();
  if (rays_.width() != w || rays_.height() != h) rays_.reset(w, h, scanner_.fov_rad);
  p_S_.resize(n);
  p_W_.resize(n);
  n_W_.resize(n);
  hit_.resize(n);
  state_.assign(n, 0);

  const Eigen::Matrix3f R_WS = X_WS.linear().cast<float>();
  const Eigen::Vector3f t_WS = X_WS.translation().cast<float>();
  const std::size_t rows = static_cast<std::size_t>(h);
  range_image_to_scanner_points(image, rays_, p_S_.data(), hit_.data(), parallelism_);
  // Second pass: world points, box test, normals (states: 0 no return, 1 outside the box,
  // 2 no normal, 3 candidate).
  const float radius2 = static_cast<float>(config_.normal_radius_m * config_.normal_radius_m);
  parallel_for(rows, parallelism_, [&](std::size_t row) {
    for (int col = 0; col < w; ++col) {
      const std::size_t i = row * w + col;
      if (!hit_[i]) continue;
      p_W_[i] = R_WS * p_S_[i] + t_WS;
      if (!object_bbox_.contains(p_W_[i].cast<double>())) {
        state_[i] = 1;
        continue;
      }
      Eigen::Vector3f normal_S;
      if (!window_normal(p_S_.data(), hit_.data(), w, h, static_cast<int>(row), col, config_.normal_window_px,
                         radius2, config_.min_normal_neighbours, &normal_S)) {
        state_[i] = 2;
        continue;
      }
      n_W_[i] = R_WS * normal_S;
      state_[i] = 3;
    }
  });

  // Serial merge in pixel order. Accepted points are collected first (the model is resized
  // once); index j >= base refers to added_[j - base].
  const std::size_t base = model.size();
  added_.clear();
  auto position = [&](std::uint32_t j) -> Eigen::Vector3f {
    return j < base ? Eigen::Vector3f(model.xyz().col(j)) : p_W_[added_[j - base]];
  };
  const float spacing2 = static_cast<float>(config_.spacing_m * config_.spacing_m);
  for (std::size_t i = 0; i < n; ++i) {
    if (state_[i] == 0) continue;
    ++stats_.returns;
    if (state_[i] == 1) continue;
    ++stats_.inside_bbox;
    if (state_[i] == 2) {
      ++stats_.without_normal;
      continue;
    }
    const Eigen::Vector3f& p = p_W_[i];
    const Eigen::Vector3i cell = cells_.cell_of(p.data());
    // A duplicate if its cell is taken or a model point lies closer than the spacing; then every
    // earlier model point it falls on (its cell's, and those closer than the spacing) was seen
    // by this scan again.
    bool duplicate = false;
    auto saw = [&](std::uint32_t j) {
      duplicate = true;
      // Points added by this scan have last_integration_ == integration_ already.
      if (j < base && last_integration_[j] != integration_) {
        last_integration_[j] = integration_;
        std::uint16_t& count = model.mutable_scan_count()[j];
        if (count < 65535) ++count;
      }
    };
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const std::uint32_t j = hash_.find(CellIndex::key(cell.x() + dx, cell.y() + dy, cell.z() + dz));
          if (j == CellHash::kNone) continue;
          if ((dx == 0 && dy == 0 && dz == 0) || (position(j) - p).squaredNorm() < spacing2) saw(j);
        }
    if (duplicate) {
      ++stats_.duplicates;
      continue;
    }
    hash_.set(CellIndex::key(cell), static_cast<std::uint32_t>(base + added_.size()));
    added_.push_back(static_cast<std::uint32_t>(i));
  }
  model.resize(base + added_.size());
  for (std::size_t a = 0; a < added_.size(); ++a) {
    const auto index = static_cast<Eigen::Index>(base + a);
    model.mutable_xyz().col(index) = p_W_[added_[a]];
    model.mutable_normals().col(index) = n_W_[added_[a]];
    model.mutable_scan_count()[base + a] = 1;
  }
  last_integration_.resize(model.size(), integration_);
  stats_.added = added_.size();
  indexed_size_ = model.size();
  stats_.model_points = model.size();
}

}  // namespace insitu
