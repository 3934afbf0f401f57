#include "stages/targets.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "kernels/normals.h"
#include "stages/register.h"

namespace insitu {

bool TargetConfig::is_valid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(d_res_m > 0.0) || !std::isfinite(d_res_m)) return fail("d_res_m must be > 0");
  if (!(spacing_m > 0.0) || !std::isfinite(spacing_m)) return fail("spacing_m must be > 0");
  if (!(pca_radius_m > 0.0) || !std::isfinite(pca_radius_m)) return fail("pca_radius_m must be > 0");
  if (min_neighbours < 3) return fail("min_neighbours must be >= 3");
  if (!(merge_distance_m >= 0.0) || !std::isfinite(merge_distance_m))
    return fail("merge_distance_m must be >= 0");
  if (!(jump_noise_sigmas > 0.0)) return fail("jump_noise_sigmas must be > 0");
  if (!(max_incidence_rad < kPi / 2)) return fail("max_incidence_rad must be < pi/2");
  if (!(seen_tolerance_m >= 0.0)) return fail("seen_tolerance_m must be >= 0");
  return true;
}

TargetStage::TargetStage(const ScannerConfig& scanner, const Aabb& object_bbox, TargetConfig config,
                         Parallelism parallelism, TargetStageBuffers buffers)
    : scanner_(scanner),
      object_bbox_(object_bbox),
      config_(config),
      parallelism_(parallelism),
      names_(std::move(buffers)) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("TargetConfig: " + error);
  rule_ = DiscontinuityRule::for_scanner(scanner, config_.jump_noise_sigmas,
                                         config_.max_incidence_rad, config_.image_border);
  target_sampling_ = {static_cast<float>(config_.spacing_m), static_cast<float>(config_.d_res_m)};
  surface_sampling_ = {static_cast<float>(config_.spacing_m),
                       static_cast<float>(config_.d_res_m + config_.pca_radius_m)};
  rays_.reset(scanner.width, scanner.height, scanner.fov_rad);
  // Cells of twice the merge distance: a ball of that radius meets at most 2 cells per axis.
  merge_cells_ = CellIndex(config_.merge_distance_m > 0.0 ? 2.0 * config_.merge_distance_m : 1.0);
}

std::vector<std::string> TargetStage::reads() const {
  std::vector<std::string> r = buffer_names(names_.scan);
  if (!names_.registration.empty()) r.push_back(std::string(names_.registration.name));
  r.push_back(std::string(names_.model.name));
  r.push_back(std::string(names_.targets.name));  // updated in place: the set of the scans before
  return r;
}

std::vector<std::string> TargetStage::writes() const { return buffer_names(names_.targets); }

void TargetStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(names_.scan);
  const Pose X_WS = names_.registration.empty()
                        ? scan.X_WS
                        : buffers.get(names_.registration).X_WS;
  // The loop annotates the attempts of the targets it aimed at (TargetSet::attempts) in the
  // buffer between runs; the buffer still holds this stage's last output, target for target.
  TargetSet& out = buffers.get(names_.targets);
  if (out.size() == targets_.size()) targets_.mutable_attempts() = out.attempts();
  update(scan.image, X_WS, scan.index, buffers.get(names_.model));
  out = targets_;
}

void TargetStage::reset() {
  targets_.clear();
  views_.clear();
  stats_ = {};
}

void TargetStage::check_image(const RangeImage& image) const {
  const int w = scanner_.width;
  const int h = scanner_.height;
  if (image.width != w || image.height != h ||
      image.range_m.size() != static_cast<std::size_t>(w) * h) {
    std::ostringstream message;
    message << "TargetStage: the range image is " << image.width << " x " << image.height
            << " with " << image.range_m.size() << " ranges, the scanner " << w << " x " << h;
    throw std::invalid_argument(message.str());
  }
}

void TargetStage::make_candidates(const RangeImage& image, const Pose& X_WS) {
  row_offsets_.resize(static_cast<std::size_t>(scanner_.height) + 1);
  const std::size_t n_lines = count_occlusion_lines(image, rays_, rule_, parallelism_, row_offsets_.data());
  lines_.resize(n_lines);
  extract_occlusion_lines(image, rays_, X_WS, rule_, row_offsets_.data(), parallelism_, lines_.data());

  sample_offsets_.resize(n_lines + 1);
  const std::size_t n_samples =
      count_line_samples(n_lines, lines_.data(), target_sampling_, sample_offsets_.data());
  sample_xyz_.resize(3, static_cast<Eigen::Index>(n_samples));
  sample_far_.resize(n_samples);
  sample_line_.resize(n_samples);
  sample_lines(n_lines, lines_.data(), target_sampling_, sample_offsets_.data(), parallelism_,
               sample_xyz_.data(), sample_far_.data(), sample_line_.data());

  candidates_.clear();
  for (std::size_t s = 0; s < n_samples; ++s) {
    const OcclusionLine& line = lines_[sample_line_[s]];
    const Eigen::Vector3f anchor = sample_far_[s] ? line.far_W() : line.near_W;
    if (object_bbox_.contains(anchor.cast<double>()) &&
        object_bbox_.contains(sample_xyz_.col(static_cast<Eigen::Index>(s)).cast<double>()))
      candidates_.push_back(static_cast<std::uint32_t>(s));
  }
  stats_.lines = n_lines;
  stats_.samples = n_samples;
  stats_.in_bbox = candidates_.size();
}

void TargetStage::index_for_merge(const TargetSet& set, std::size_t count) {
  merge_hash_.clear(count + candidates_.size());
  merge_next_.assign(count, CellHash::kNone);
  if (config_.merge_distance_m <= 0.0) return;
  for (std::size_t t = 0; t < count; ++t) {
    const std::uint64_t key =
        CellIndex::key(merge_cells_.cell_of(set.position_W().col(static_cast<Eigen::Index>(t)).data()));
    merge_next_[t] = merge_hash_.find(key);
    merge_hash_.set(key, static_cast<std::uint32_t>(t));
  }
}

void TargetStage::merge_into(TargetSet* out, std::size_t existing, int scan_index) {
  const float merge2 = static_cast<float>(config_.merge_distance_m * config_.merge_distance_m);
  const bool merging = config_.merge_distance_m > 0.0;
  std::size_t kept = 0;
  for (std::size_t c = 0; c < candidates_.size(); ++c) kept += keep_[c] ? 1 : 0;
  out->resize(existing);
  // Reserve by resizing to the upper bound, then trimming: one allocation per column.
  out->resize(existing + kept);
  target_line_.clear();
  std::size_t size = existing;
  for (std::size_t c = 0; c < candidates_.size(); ++c) {
    if (!keep_[c]) continue;
    const std::uint32_t s = candidates_[c];
    const Eigen::Vector3f p = sample_xyz_.col(static_cast<Eigen::Index>(s));
    if (merging) {
      const Eigen::Vector3i cell = merge_cells_.cell_of(p.data());
      // Per axis, the neighbour cell on the side of p's nearer face: with cells of 2 d, the
      // ball of radius d about p lies in these 2 x 2 x 2 cells. Searched in a fixed order, the
      // first target closer than d wins.
      Eigen::Vector3i side;
      for (int a = 0; a < 3; ++a) {
        const double u = static_cast<double>(p[a]) * merge_cells_.inverse_cell_m - cell[a];
        side[a] = u < 0.5 ? -1 : 1;
      }
      std::uint32_t into = CellHash::kNone;
      for (int corner = 0; corner < 8 && into == CellHash::kNone; ++corner) {
        const int i = cell.x() + ((corner & 1) ? side.x() : 0);
        const int j = cell.y() + ((corner & 2) ? side.y() : 0);
        const int k = cell.z() + ((corner & 4) ? side.z() : 0);
        for (std::uint32_t t = merge_hash_.find(CellIndex::key(i, j, k)); t != CellHash::kNone;
             t = merge_next_[t])
          if ((out->position_W().col(t) - p).squaredNorm() < merge2) {
            into = t;
            break;
          }
      }
      if (into != CellHash::kNone) {
        out->mutable_weight()[into] += 1.0f;
        ++stats_.merged;
        continue;
      }
      const std::uint64_t key = CellIndex::key(cell);
      merge_next_.push_back(merge_hash_.find(key));
      merge_hash_.set(key, static_cast<std::uint32_t>(size));
    }
    const auto t = static_cast<Eigen::Index>(size);
    out->mutable_position_W().col(t) = p;
    out->mutable_normal_W().col(t).setZero();
    out->mutable_kind()[size] = sample_far_[s] ? TargetKind::kFar : TargetKind::kNear;
    out->mutable_scan_index()[size] = scan_index;
    out->mutable_weight()[size] = 1.0f;
    out->mutable_pca_normal()[size] = 0;
    out->mutable_attempts()[size] = 0;
    target_line_.push_back(sample_line_[s]);
    ++size;
  }
  out->resize(size);
  stats_.added = size - existing;
}

void TargetStage::occlusion_points(Eigen::Matrix3Xf* xyz_W) {
  occlusion_offsets_.resize(lines_.size() + 1);
  const std::size_t n =
      count_line_samples(lines_.size(), lines_.data(), surface_sampling_, occlusion_offsets_.data());
  xyz_W->resize(3, static_cast<Eigen::Index>(n));
  occlusion_far_.resize(n);
  occlusion_line_.resize(n);
  sample_lines(lines_.size(), lines_.data(), surface_sampling_, occlusion_offsets_.data(),
               parallelism_, xyz_W->data(), occlusion_far_.data(), occlusion_line_.data());
}

void TargetStage::compute_normals(const PointSet& model, const Pose& X_WS, TargetSet* out,
                                  std::size_t first) {
  const Eigen::Vector3f origin_W = X_WS.translation().cast<float>();
  const auto radius = static_cast<float>(config_.pca_radius_m);

  for (const TargetKind kind : {TargetKind::kFar, TargetKind::kNear}) {
    query_target_.clear();
    for (std::size_t i = first; i < out->size(); ++i)
      if (out->kind()[i] == kind) query_target_.push_back(static_cast<std::uint32_t>(i));
    const std::size_t m = query_target_.size();
    if (m == 0) continue;
    query_xyz_.resize(3, static_cast<Eigen::Index>(m));
    for (std::size_t q = 0; q < m; ++q)
      query_xyz_.col(static_cast<Eigen::Index>(q)) = out->position_W().col(query_target_[q]);
    query_normals_.setZero(3, static_cast<Eigen::Index>(m));
    query_ok_.assign(m, 0);

    if (kind == TargetKind::kNear && config_.near_normals == NearNormalSource::kOcclusionSurface) {
      // The occlusion surface only, its neighbours found through the image (no tree to build).
      end_offsets_.resize(static_cast<std::size_t>(scanner_.width) * scanner_.height + 1);
      if (ends_.size() < 2 * lines_.size()) ends_.resize(2 * lines_.size());  // (never shrunk)
      // Near targets lie inside object_bbox: ends farther than the radius from it cannot count.
      index_occlusion_ends(lines_.size(), lines_.data(), surface_sampling_,
                           X_WS.translation().cast<float>(), scanner_.width, scanner_.height,
                           &object_bbox_, radius, end_offsets_.data(),
                           ends_.data());
      query_neighbours_.resize(m);
      occlusion_surface_normals(ends_.data(), end_offsets_.data(), rays_, X_WS,
                                surface_sampling_.spacing_m, m, query_xyz_.data(), radius,
                                config_.min_neighbours, parallelism_, query_normals_.data(),
                                query_neighbours_.data());
      for (std::size_t q = 0; q < m; ++q)
        query_ok_[q] = query_neighbours_[q] >= static_cast<std::uint32_t>(config_.min_neighbours) ? 1 : 0;
    } else {
      // A kd-tree over the model (far), or the model and the occlusion surface (near), each cut
      // to the points within the PCA radius's cells of a query: few far targets need not pay for
      // a tree over the whole model.
      const Eigen::Matrix3Xf* source = &model.xyz();
      if (kind == TargetKind::kNear) {
        occlusion_points(&occlusion_xyz_);
        cloud_xyz_.resize(3, model.xyz().cols() + occlusion_xyz_.cols());
        cloud_xyz_.leftCols(model.xyz().cols()) = model.xyz();
        cloud_xyz_.rightCols(occlusion_xyz_.cols()) = occlusion_xyz_;
        source = &cloud_xyz_;
      }
      const CellIndex cells(config_.pca_radius_m);
      cell_marks_.clear(27 * m);
      Eigen::Array3f lo = Eigen::Array3f::Constant(std::numeric_limits<float>::infinity());
      Eigen::Array3f hi = -lo;
      for (std::size_t q = 0; q < m; ++q) {
        const Eigen::Vector3f p = query_xyz_.col(static_cast<Eigen::Index>(q));
        lo = lo.min(p.array() - radius);
        hi = hi.max(p.array() + radius);
        const Eigen::Vector3i c = cells.cell_of(p.data());
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx)
              cell_marks_.set(CellIndex::key(c.x() + dx, c.y() + dy, c.z() + dz), 1);
      }
      // The points in the queries' cells (cell edge = radius, so all within the radius of a
      // query), behind a cheap box test.
      std::size_t kept = 0;
      subset_xyz_.resize(3, source->cols());
      for (Eigen::Index j = 0; j < source->cols(); ++j) {
        const Eigen::Array3f p = source->col(j).array();
        if ((p < lo).any() || (p > hi).any()) continue;
        if (cell_marks_.find(CellIndex::key(cells.cell_of(source->col(j).data()))) != CellHash::kNone)
          subset_xyz_.col(static_cast<Eigen::Index>(kept++)) = source->col(j);
      }
      if (kept > 0) {
        tree_.build(kept, subset_xyz_.data());
        pca_normals(tree_, m, query_xyz_.data(), radius, config_.min_neighbours, origin_W,
                    query_normals_.data(), query_ok_.data());
      }
    }

    for (std::size_t q = 0; q < m; ++q) {
      const std::uint32_t t = query_target_[q];
      const OcclusionLine& line = lines_[target_line_[t - first]];
      const Eigen::Vector3f p = out->position_W().col(t);
      const Eigen::Vector3f fitted = query_normals_.col(static_cast<Eigen::Index>(q));
      Eigen::Vector3f normal;
      if (kind == TargetKind::kFar) {
        // Towards the scanner that saw the far surface (pca_normals oriented it so).
        normal = query_ok_[q] ? fitted : Eigen::Vector3f((origin_W - p).normalized());
      } else {
        // Away from the seen surface, to the side the neighbouring ray passed.
        normal = query_ok_[q] ? fitted : line.side_W;
        if (normal.dot(line.side_W) < 0.0f) normal = -normal;
      }
      out->mutable_normal_W().col(t) = normal;
      out->mutable_pca_normal()[t] = query_ok_[q];
    }
  }
}

void TargetStage::extract(const RangeImage& image, const Pose& X_WS, int scan_index,
                          const PointSet& model, TargetSet* out) {
  check_image(image);
  stats_ = {};
  make_candidates(image, X_WS);
  keep_.assign(candidates_.size(), 1);
  out->clear();
  index_for_merge(*out, 0);
  merge_into(out, 0, scan_index);
  compute_normals(model, X_WS, out, 0);
  stats_.total = out->size();
}

void TargetStage::update(const RangeImage& image, const Pose& X_WS, int scan_index,
                         const PointSet& model) {
  check_image(image);
  stats_ = {};
  const auto tolerance = static_cast<float>(config_.seen_tolerance_m);
  const auto max_range = static_cast<float>(scanner_.max_range_m);

  // 1. Retire the targets this scan observes.
  if (!targets_.empty()) {
    observed_.resize(targets_.size());
    observed_by_scan(targets_.size(), targets_.position_W().data(), image, rays_, X_WS, rule_,
                     tolerance, max_range, parallelism_, observed_.data());
    std::vector<std::uint8_t> keep(targets_.size());
    for (std::size_t i = 0; i < keep.size(); ++i) {
      keep[i] = observed_[i] ? 0 : 1;
      stats_.retired += observed_[i];
    }
    targets_.keep_if(keep);
  }

  // 2. This scan's samples inside the box.
  make_candidates(image, X_WS);

  // 3. Drop those an earlier scan observed.
  keep_.assign(candidates_.size(), 1);
  if (!views_.empty() && !candidates_.empty()) {
    query_xyz_.resize(3, static_cast<Eigen::Index>(candidates_.size()));
    for (std::size_t c = 0; c < candidates_.size(); ++c)
      query_xyz_.col(static_cast<Eigen::Index>(c)) = sample_xyz_.col(candidates_[c]);
    observed_.resize(candidates_.size());
    for (const View& view : views_) {
      observed_by_scan(candidates_.size(), query_xyz_.data(), view.image, rays_, view.X_WS, rule_,
                       tolerance, max_range, parallelism_, observed_.data());
      for (std::size_t c = 0; c < candidates_.size(); ++c)
        if (observed_[c] && keep_[c]) {
          keep_[c] = 0;
          ++stats_.seen_before;
        }
    }
  }

  // 4. Merge into the kept targets; 5. normals of the new ones.
  const std::size_t existing = targets_.size();
  index_for_merge(targets_, existing);
  merge_into(&targets_, existing, scan_index);
  compute_normals(model, X_WS, &targets_, existing);

  views_.push_back({image, X_WS});
  stats_.total = targets_.size();
}

}  // namespace insitu
