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
  if (!(boundary.radius_m > 0.0f) || !std::isfinite(boundary.radius_m))
    return fail("boundary.radius_m must be > 0");
  if (boundary.min_neighbours < 1) return fail("boundary.min_neighbours must be >= 1");
  if (!(boundary.max_gap_rad > 0.0f && boundary.max_gap_rad < 2.0f * static_cast<float>(kPi)))
    return fail("boundary.max_gap_rad must be in (0, 2 pi)");
  if (!(boundary_sample_m > 0.0) || !std::isfinite(boundary_sample_m))
    return fail("boundary_sample_m must be > 0");
  if (!(boundary_spacing_m > 0.0) || !std::isfinite(boundary_spacing_m))
    return fail("boundary_spacing_m must be > 0");
  if (!(boundary_offset_m > seen_tolerance_m && boundary_offset_m <= d_res_m))
    return fail("boundary_offset_m must be in (seen_tolerance_m, d_res_m]");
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
  // A refused scan (stages/register.h) leaves the targets as they were.
  if (!names_.registration.empty() && buffers.get(names_.registration).refused()) return;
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

std::uint32_t TargetStage::merge_target(const TargetSet& out, const Eigen::Vector3f& p) const {
  if (config_.merge_distance_m <= 0.0) return CellHash::kNone;
  const float merge2 = static_cast<float>(config_.merge_distance_m * config_.merge_distance_m);
  const Eigen::Vector3i cell = merge_cells_.cell_of(p.data());
  // Per axis, the neighbour cell on the side of p's nearer face: with cells of 2 d, the ball of
  // radius d about p lies in these 2 x 2 x 2 cells. Searched in a fixed order, the first target
  // closer than d wins.
  Eigen::Vector3i side;
  for (int a = 0; a < 3; ++a) {
    const double u = static_cast<double>(p[a]) * merge_cells_.inverse_cell_m - cell[a];
    side[a] = u < 0.5 ? -1 : 1;
  }
  for (int corner = 0; corner < 8; ++corner) {
    const int i = cell.x() + ((corner & 1) ? side.x() : 0);
    const int j = cell.y() + ((corner & 2) ? side.y() : 0);
    const int k = cell.z() + ((corner & 4) ? side.z() : 0);
    for (std::uint32_t t = merge_hash_.find(CellIndex::key(i, j, k)); t != CellHash::kNone;
         t = merge_next_[t])
      if ((out.position_W().col(t) - p).squaredNorm() < merge2) return t;
  }
  return CellHash::kNone;
}

void TargetStage::index_target(std::uint32_t t, const Eigen::Vector3f& p) {
  if (config_.merge_distance_m <= 0.0) return;
  const std::uint64_t key = CellIndex::key(merge_cells_.cell_of(p.data()));
  if (merge_next_.size() <= t) merge_next_.resize(t + 1, CellHash::kNone);
  merge_next_[t] = merge_hash_.find(key);
  merge_hash_.set(key, t);
}

std::size_t TargetStage::drop_observed(const RangeImage& image, const Pose& X_WS, std::size_t n) {
  observed_.resize(n);
  observed_by_scan(n, query_xyz_.data(), image, rays_, X_WS, rule_,
                   static_cast<float>(config_.seen_tolerance_m),
                   static_cast<float>(scanner_.max_range_m), parallelism_, observed_.data());
  std::size_t dropped = 0;
  for (std::size_t c = 0; c < n; ++c)
    if (observed_[c] && keep_[c]) {
      keep_[c] = 0;
      ++dropped;
    }
  return dropped;
}

void TargetStage::set_new_target(TargetSet* out, std::size_t i, const Eigen::Vector3f& p,
                                 const Eigen::Vector3f& normal, TargetKind kind, int scan_index,
                                 std::uint8_t pca_normal) {
  const auto c = static_cast<Eigen::Index>(i);
  out->mutable_position_W().col(c) = p;
  out->mutable_normal_W().col(c) = normal;
  out->mutable_kind()[i] = kind;
  out->mutable_scan_index()[i] = scan_index;
  out->mutable_weight()[i] = 1.0f;
  out->mutable_pca_normal()[i] = pca_normal;
  out->mutable_attempts()[i] = 0;
}

void TargetStage::merge_into(TargetSet* out, std::size_t existing, int scan_index) {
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
    const std::uint32_t into = merge_target(*out, p);
    if (into != CellHash::kNone) {
      out->mutable_weight()[into] += 1.0f;
      ++stats_.merged;
      continue;
    }
    index_target(static_cast<std::uint32_t>(size), p);
    // The normal comes later (compute_normals()).
    set_new_target(out, size, p, Eigen::Vector3f::Zero(),
                   sample_far_[s] ? TargetKind::kFar : TargetKind::kNear, scan_index,
                   /*pca_normal=*/0);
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

void TargetStage::add_boundary_targets(const RangeImage& image, const Pose& X_WS, int scan_index,
                                       const PointSet& model) {
  if (!config_.boundary_targets || model.empty() || !model.has_normals()) return;
  const BoundaryRule& rule = config_.boundary;
  // Cells of the rule's radius: a model point within the radius of a return lies in one of the
  // 27 cells about the return's, and its neighbours in the 125 about it.
  const CellIndex cells(rule.radius_m);
  scan_cells_.clear(1024);
  scan_cell_list_.clear();
  const Eigen::Matrix3f R = X_WS.rotation().cast<float>();
  const Eigen::Vector3f t = X_WS.translation().cast<float>();
  for (int row = 0; row < image.height; ++row)
    for (int col = 0; col < image.width; ++col) {
      const float r = image.range_m[static_cast<std::size_t>(row) * image.width + col];
      if (!(r > 0.0f) || !std::isfinite(r)) continue;
      const Eigen::Vector3f p = R * (r * rays_.ray_S(row, col)) + t;
      if (!object_bbox_.contains(p.cast<double>())) continue;
      const Eigen::Vector3i cell = cells.cell_of(p.data());
      const std::uint64_t key = CellIndex::key(cell);
      if (scan_cells_.find(key) != CellHash::kNone) continue;
      scan_cells_.set(key, 1);
      scan_cell_list_.push_back(cell);
    }
  if (scan_cell_list_.empty()) return;
  query_cells_.clear(27 * scan_cell_list_.size());
  tree_cells_.clear(125 * scan_cell_list_.size());
  for (const Eigen::Vector3i& cell : scan_cell_list_) {
    const int i = cell.x(), j = cell.y(), k = cell.z();
    for (int dz = -2; dz <= 2; ++dz)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const std::uint64_t near = CellIndex::key(i + dx, j + dy, k + dz);
          tree_cells_.set(near, 1);
          if (std::abs(dx) <= 1 && std::abs(dy) <= 1 && std::abs(dz) <= 1)
            query_cells_.set(near, 1);
        }
  }

  // The tree's points and the tested ones (the first model point per sample cube).
  const CellIndex samples(config_.boundary_sample_m);
  sample_cells_.clear(4096);
  std::size_t in_tree = 0;
  boundary_xyz_.resize(3, static_cast<Eigen::Index>(model.size()));
  boundary_query_.clear();
  for (std::size_t j = 0; j < model.size(); ++j) {
    const auto c = static_cast<Eigen::Index>(j);
    const float* p = model.xyz().col(c).data();
    const std::uint64_t key = CellIndex::key(cells.cell_of(p));
    if (tree_cells_.find(key) == CellHash::kNone) continue;
    boundary_xyz_.col(static_cast<Eigen::Index>(in_tree++)) = model.xyz().col(c);
    if (query_cells_.find(key) == CellHash::kNone) continue;
    const std::uint64_t sample = CellIndex::key(samples.cell_of(p));
    if (sample_cells_.find(sample) != CellHash::kNone) continue;
    sample_cells_.set(sample, 1);
    boundary_query_.push_back(static_cast<std::uint32_t>(j));
  }
  const std::size_t m = boundary_query_.size();
  stats_.boundary_tested = m;
  if (m == 0) return;
  boundary_tree_.build(in_tree, boundary_xyz_.data());
  proposal_xyz_.resize(3, static_cast<Eigen::Index>(m));
  boundary_normals_.resize(3, static_cast<Eigen::Index>(m));
  for (std::size_t q = 0; q < m; ++q) {
    proposal_xyz_.col(static_cast<Eigen::Index>(q)) = model.xyz().col(boundary_query_[q]);
    boundary_normals_.col(static_cast<Eigen::Index>(q)) = model.normals().col(boundary_query_[q]);
  }
  boundary_gap_.resize(m);
  boundary_outward_.resize(3, static_cast<Eigen::Index>(m));
  surface_boundary(boundary_tree_, m, proposal_xyz_.data(), boundary_normals_.data(), rule,
                   parallelism_, boundary_gap_.data(), boundary_outward_.data());

  // Per spacing cube, the boundary point with the widest sector (ties: the first tested).
  const CellIndex spacing(config_.boundary_spacing_m);
  spacing_cells_.clear(1024);
  boundary_best_.clear();
  for (std::size_t q = 0; q < m; ++q) {
    if (!(boundary_gap_[q] > rule.max_gap_rad)) continue;
    ++stats_.boundary_points;
    const std::uint64_t key =
        CellIndex::key(spacing.cell_of(proposal_xyz_.col(static_cast<Eigen::Index>(q)).data()));
    const std::uint32_t slot = spacing_cells_.find(key);
    if (slot == CellHash::kNone) {
      spacing_cells_.set(key, static_cast<std::uint32_t>(boundary_best_.size()));
      boundary_best_.push_back(static_cast<std::uint32_t>(q));
    } else if (boundary_gap_[q] > boundary_gap_[boundary_best_[slot]]) {
      boundary_best_[slot] = static_cast<std::uint32_t>(q);
    }
  }
  // The proposals, in the order of their cubes' first boundary point.
  const auto offset = static_cast<float>(config_.boundary_offset_m);
  std::size_t proposals = 0;
  query_xyz_.resize(3, static_cast<Eigen::Index>(boundary_best_.size()));
  for (const std::uint32_t q : boundary_best_) {
    const auto c = static_cast<Eigen::Index>(q);
    const Eigen::Vector3f p = proposal_xyz_.col(c) + offset * boundary_outward_.col(c);
    if (!object_bbox_.contains(p.cast<double>())) continue;
    boundary_best_[proposals] = q;
    query_xyz_.col(static_cast<Eigen::Index>(proposals)) = p;
    ++proposals;
  }
  boundary_best_.resize(proposals);
  stats_.boundary_samples = proposals;
  if (proposals == 0) return;

  // Drop those a scan observed, this one included.
  keep_.assign(proposals, 1);
  stats_.boundary_seen += drop_observed(image, X_WS, proposals);
  for (const View& view : views_)
    stats_.boundary_seen += drop_observed(view.image, view.X_WS, proposals);

  // Merge (step 4's rule) into the targets: resized to the upper bound, then trimmed.
  std::size_t size = targets_.size();
  targets_.resize(size + static_cast<std::size_t>(std::count(keep_.begin(), keep_.end(), 1)));
  for (std::size_t c = 0; c < proposals; ++c) {
    if (!keep_[c]) continue;
    const Eigen::Vector3f p = query_xyz_.col(static_cast<Eigen::Index>(c));
    const std::uint32_t into = merge_target(targets_, p);
    if (into != CellHash::kNone) {
      targets_.mutable_weight()[into] += 1.0f;
      continue;
    }
    index_target(static_cast<std::uint32_t>(size), p);
    set_new_target(&targets_, size, p, boundary_normals_.col(boundary_best_[c]),
                   TargetKind::kBoundary, scan_index, /*pca_normal=*/1);
    ++size;
    ++stats_.boundary_added;
  }
  targets_.resize(size);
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
    for (const View& view : views_)
      stats_.seen_before += drop_observed(view.image, view.X_WS, candidates_.size());
  }

  // 4. Merge into the kept targets; 5. normals of the new ones.
  const std::size_t existing = targets_.size();
  index_for_merge(targets_, existing);
  merge_into(&targets_, existing, scan_index);
  compute_normals(model, X_WS, &targets_, existing);
  // 6. Boundary targets.
  add_boundary_targets(image, X_WS, scan_index, model);

  views_.push_back({image, X_WS});
  stats_.total = targets_.size();
}

}  // namespace insitu
