#include "kernels/tsdf.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <unordered_set>

namespace insitu {

namespace {

constexpr int kMaxAxisVoxels = 1 << 20;  // a vertex key packs 20 bits a coordinate

// Corner c of a cube (bit 0: +x, bit 1: +y, bit 2: +z) as an offset.
Eigen::Vector3i corner_offset(int c) { return {c & 1, (c >> 1) & 1, (c >> 2) & 1}; }

// The six tetrahedra of the cube's main diagonal (0 to 7): one a permutation of the axes, each
// a chain of corners 0, e_a, e_a + e_b, 7. Any two corners of one are ordered by inclusion of
// their bits, so every edge runs from a lower voxel by a step of non-negative offsets, and the
// same split in every cube gives neighbouring cubes the same face triangles.
constexpr std::array<std::array<int, 4>, 6> kTetrahedra = {{
    {0, 1, 3, 7},
    {0, 1, 5, 7},
    {0, 2, 3, 7},
    {0, 2, 6, 7},
    {0, 4, 5, 7},
    {0, 4, 6, 7},
}};

std::uint64_t voxel_key(const Eigen::Vector3i& v) {
  return static_cast<std::uint64_t>(v.x()) | (static_cast<std::uint64_t>(v.y()) << 20) |
         (static_cast<std::uint64_t>(v.z()) << 40);
}

// An edge of the tetrahedra: its lower voxel and the step (bits of the offset, 1..7); step 0 is
// the voxel itself.
std::uint64_t edge_key(const Eigen::Vector3i& lower, int step) {
  return voxel_key(lower) * 8 + static_cast<std::uint64_t>(step);
}

// One block's triangles: its vertices (edge keys in the order its oriented triangles first use
// them, with their points and the field's gradient there, zero for none) and three vertex indices a
// triangle.
struct BlockTriangles {
  std::vector<std::uint64_t> keys;
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;
  std::vector<int> corners;
};

// The pixel a direction falls in along one image axis, without trigonometry: the pixel
// boundaries' values of a monotonic function of the angle (tan of alpha for columns, sin of
// beta for rows), a uniform table over that range for a first guess, then a step or two to the
// exact pixel. Pixel i covers [bound[i], bound[i + 1]), as the nearest pixel centre in angle
// does.
class AxisLookup {
 public:
  template <class Fn>
  AxisLookup(int pixels, double fov_rad, Fn&& of_angle)
      : bounds_(static_cast<std::size_t>(pixels) + 1) {
    for (int i = 0; i <= pixels; ++i)
      bounds_[static_cast<std::size_t>(i)] =
          static_cast<float>(of_angle((2.0 * i / pixels - 1.0) * fov_rad / 2.0));
    lo_ = bounds_.front();
    const std::size_t bins = 4 * static_cast<std::size_t>(pixels);
    scale_ = static_cast<float>(bins) / (bounds_.back() - lo_);
    first_.resize(bins + 1);
    int at = 0;
    for (std::size_t b = 0; b <= bins; ++b) {
      const float value = lo_ + static_cast<float>(b) / scale_;
      while (at + 1 < pixels && bounds_[static_cast<std::size_t>(at) + 1] <= value) ++at;
      first_[b] = at;
    }
  }
  /// The pixel of `value`, or -1 outside the image.
  int pixel(float value) const {
    if (!(value >= bounds_.front() && value < bounds_.back())) return -1;
    const auto bin = std::min(first_.size() - 1, static_cast<std::size_t>((value - lo_) * scale_));
    int at = first_[bin];
    const int last = static_cast<int>(bounds_.size()) - 2;
    while (at > 0 && value < bounds_[static_cast<std::size_t>(at)]) --at;
    while (at < last && value >= bounds_[static_cast<std::size_t>(at) + 1]) ++at;
    return at;
  }

 private:
  std::vector<float> bounds_;
  std::vector<int> first_;
  float lo_ = 0, scale_ = 1;
};

}  // namespace

bool TsdfConfig::is_valid(std::string* error) const {
  auto fail = [&](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(voxel_m > 0) || !std::isfinite(voxel_m)) return fail("tsdf.voxel_m must be > 0");
  if (!(truncation_m >= 2 * voxel_m) || !std::isfinite(truncation_m))
    return fail("tsdf.truncation_m must be at least twice voxel_m");
  if (!(min_cos > 0 && min_cos <= 1)) return fail("tsdf.min_cos must be in (0, 1]");
  if (!(reference_range_m > 0) || !std::isfinite(reference_range_m))
    return fail("tsdf.reference_range_m must be > 0");
  if (!(min_weight > 0) || !std::isfinite(min_weight)) return fail("tsdf.min_weight must be > 0");
  return true;
}

TsdfVolume::TsdfVolume(const Aabb& bounds_W, TsdfConfig config)
    : bounds_(bounds_W), config_(config) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument(error);
  const Eigen::Vector3d size = bounds_.size();
  if (!((size.array() > 0).all())) throw std::invalid_argument("TsdfVolume: the box is empty");
  for (int k = 0; k < 3; ++k) {
    const double n = std::ceil(size[k] / config_.voxel_m);
    if (n > kMaxAxisVoxels)
      throw std::invalid_argument("TsdfVolume: more than 2^20 voxels along an axis");
    dims_[k] = std::max(1, static_cast<int>(n));
  }
}

std::int32_t TsdfVolume::find_block(const Eigen::Vector3i& b) const {
  const auto it = block_of_.find(block_key(b));
  return it == block_of_.end() ? -1 : it->second;
}

void TsdfVolume::lookup(const Eigen::Vector3i& v, float* value, float* weight) const {
  *weight = 0.0f;
  if ((v.array() < 0).any() || (v.array() >= dims_.array()).any()) return;
  const Eigen::Vector3i b = v / kBlock;
  const std::int32_t block = find_block(b);
  if (block < 0) return;
  const std::size_t i = static_cast<std::size_t>(local_index(v - b * kBlock));
  const float* values = block_values(static_cast<std::size_t>(block));
  *value = values[i];
  *weight = values[kBlockVoxels + i];
}

bool TsdfVolume::voxel(const Eigen::Vector3i& v, float* value, float* weight) const {
  float d = 0, w = 0;
  lookup(v, &d, &w);
  if (w <= 0) return false;
  *value = d;
  *weight = w;
  return true;
}

void TsdfVolume::fuse(const RangeImage& image, const PixelRayTable& rays, const Pose& X_WS,
                      Parallelism parallelism) {
  if (image.width != rays.width() || image.height != rays.height())
    throw std::invalid_argument("TsdfVolume::fuse: the image is not the ray table's size");
  const int width = image.width, height = image.height;
  const std::size_t pixels = image.size();
  pixel_weight_.assign(pixels, 0.0f);
  pixel_point_.resize(pixels);
  pixel_normal_.assign(pixels, Eigen::Vector3f::Zero());
  const float trunc = static_cast<float>(config_.truncation_m);
  const float jump = 4 * trunc;  // neighbours farther apart in range are not the same surface
  const float min_cos = static_cast<float>(config_.min_cos);
  const float reference = static_cast<float>(config_.reference_range_m);

  // Each return's point, the normal of the surface its 4-neighbours span (towards the scanner),
  // and its weight.
  parallel_for(static_cast<std::size_t>(height), parallelism, [&](std::size_t row_index) {
    const int row = static_cast<int>(row_index);
    auto point = [&](int r, int c, float range_here, Eigen::Vector3f* p) {
      if (r < 0 || r >= height || c < 0 || c >= width) return false;
      const float range = image.at(r, c);
      if (!RangeImage::is_hit(range) || std::abs(range - range_here) > jump) return false;
      *p = range * rays.ray_S(r, c);
      return true;
    };
    for (int col = 0; col < width; ++col) {
      const float range = image.at(row, col);
      if (!RangeImage::is_hit(range)) continue;
      const Eigen::Vector3f ray = rays.ray_S(row, col);
      const Eigen::Vector3f p = range * ray;
      Eigen::Vector3f a, b, du = Eigen::Vector3f::Zero(), dv = Eigen::Vector3f::Zero();
      const bool right = point(row, col + 1, range, &a), left = point(row, col - 1, range, &b);
      if (right || left) du = (right ? a : p) - (left ? b : p);
      const bool down = point(row + 1, col, range, &a), up = point(row - 1, col, range, &b);
      if (down || up) dv = (down ? a : p) - (up ? b : p);
      Eigen::Vector3f n = du.cross(dv);
      const float norm = n.norm();
      const std::size_t i = static_cast<std::size_t>(row) * width + col;
      float cos = min_cos;
      if (norm > 0) {
        n /= norm;
        if (n.dot(ray) > 0) n = -n;
        cos = std::max(min_cos, -n.dot(ray));
        pixel_normal_[i] = n;
      }
      pixel_point_[i] = p;
      pixel_weight_[i] = cos * (reference / range) * (reference / range);
    }
  });

  // The blocks within the truncation band of a return: collected per chunk of rows, then new
  // ones are allocated in the order of their keys, so the layout does not depend on chunking.
  const std::size_t tasks = static_cast<std::size_t>(std::max(1, parallelism.threads));
  std::vector<std::vector<std::uint64_t>> chunk_keys(tasks);
  const double voxel = config_.voxel_m;
  parallel_chunks(
      static_cast<std::size_t>(height), tasks, parallelism,
      [&](std::size_t task, std::size_t begin, std::size_t end) {
        std::unordered_set<std::uint64_t> seen;
        for (std::size_t row = begin; row < end; ++row) {
          for (int col = 0; col < width; ++col) {
            const float range = image.at(static_cast<int>(row), col);
            if (!RangeImage::is_hit(range)) continue;
            const Eigen::Vector3d p_W =
                X_WS * (static_cast<double>(range) *
                        rays.ray_S(static_cast<int>(row), col).cast<double>());
            const Eigen::Vector3d lo_f = (p_W - bounds_.min).array() / voxel - trunc / voxel;
            const Eigen::Vector3d hi_f = (p_W - bounds_.min).array() / voxel + trunc / voxel;
            Eigen::Vector3i lo, hi;
            bool inside = true;
            for (int k = 0; k < 3; ++k) {
              lo[k] = std::max(0, static_cast<int>(std::floor(lo_f[k])));
              hi[k] = std::min(dims_[k] - 1, static_cast<int>(std::floor(hi_f[k])));
              inside = inside && lo_f[k] < dims_[k] && hi_f[k] >= 0 && lo[k] <= hi[k];
            }
            if (!inside) continue;
            for (int z = lo.z() / kBlock; z <= hi.z() / kBlock; ++z)
              for (int y = lo.y() / kBlock; y <= hi.y() / kBlock; ++y)
                for (int x = lo.x() / kBlock; x <= hi.x() / kBlock; ++x)
                  if (seen.insert(block_key({x, y, z})).second)
                    chunk_keys[task].push_back(block_key({x, y, z}));
          }
        }
      });
  std::vector<std::uint64_t> keys;
  for (const auto& k : chunk_keys) keys.insert(keys.end(), k.begin(), k.end());
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  const std::size_t first_new = block_coord_.size();
  std::vector<std::int32_t> touched;
  touched.reserve(keys.size());
  for (const std::uint64_t key : keys) {
    const auto [it, added] =
        block_of_.try_emplace(key, static_cast<std::int32_t>(block_coord_.size()));
    if (added) {
      const std::uint64_t mask = (std::uint64_t{1} << 21) - 1;
      block_coord_.emplace_back(static_cast<int>(key & mask), static_cast<int>((key >> 21) & mask),
                                static_cast<int>(key >> 42));
    }
    touched.push_back(it->second);
  }
  while (pages_.size() * kPageBlocks < block_coord_.size())
    pages_.emplace_back(new float[kPageBlocks * 2 * kBlockVoxels]);  // zeroed block by block below

  // Every voxel of those blocks from the pixel its centre projects nearest to: one thread a
  // block, so each voxel's running mean is updated in scan order only.
  const Pose X_SW = X_WS.inverse();
  // A voxel centre in S: the block origin's, plus whole voxels along R_SW's columns.
  const Eigen::Matrix3f step_S = (X_SW.linear() * config_.voxel_m).cast<float>();
  // Columns by tan(alpha) = x / z, rows by sin(beta) = y / |p| (contract section 5's rays).
  const AxisLookup columns(width, rays.fov_rad(), [](double a) { return std::tan(a); });
  const AxisLookup rows(height, rays.fov_rad(), [](double b) { return std::sin(b); });
  parallel_for(touched.size(), parallelism, [&](std::size_t k) {
    const std::size_t block = static_cast<std::size_t>(touched[k]);
    const Eigen::Vector3i origin = block_coord_[block] * kBlock;
    float* values = block_values(block);
    float* weights = values + kBlockVoxels;
    if (block >= first_new) std::fill(values, values + 2 * kBlockVoxels, 0.0f);
    const Eigen::Vector3f origin_S = (X_SW * center_W(origin)).cast<float>();
    for (int i = 0; i < kBlockVoxels; ++i) {
      const Eigen::Vector3i l = local_voxel(i);
      if (((origin + l).array() >= dims_.array()).any()) continue;
      const Eigen::Vector3f p_S = origin_S + step_S * l.cast<float>();
      if (!(p_S.z() > 0.0f)) continue;
      // The pixel whose centre is nearest in angle (PixelRayTable::project(), rounded).
      const float distance = p_S.norm();
      const int col = columns.pixel(p_S.x() / p_S.z());
      const int row = rows.pixel(p_S.y() / distance);
      if (row < 0 || col < 0) continue;
      const std::size_t pixel =
          static_cast<std::size_t>(row) * width + static_cast<std::size_t>(col);
      const float w = pixel_weight_[pixel];
      if (w <= 0) continue;
      const float along_ray = image.range_m[pixel] - distance;
      if (along_ray < -trunc) continue;
      // The distance to the return's tangent plane where it has one: exact for a plane, and
      // free of where in the pixel the voxel's ray falls; along the ray where it has none.
      const Eigen::Vector3f& n = pixel_normal_[pixel];
      const float sdf = n.isZero() ? along_ray : n.dot(p_S - pixel_point_[pixel]);
      const float value = std::clamp(sdf / trunc, -1.0f, 1.0f);
      const float total = weights[i] + w;
      values[i] = (values[i] * weights[i] + value * w) / total;
      weights[i] = total;
    }
  });
}

FusedSurface TsdfVolume::extract(Parallelism parallelism) const {
  const float min_weight = static_cast<float>(config_.min_weight);
  // The field's gradient at voxel v (value d there): central differences, one-sided where a
  // neighbour is not usable, zero along an axis with neither.
  auto gradient = [&](const Eigen::Vector3i& v, float d) {
    // v's own block once; a neighbour in another block through lookup().
    const Eigen::Vector3i b = v / kBlock, l = v - b * kBlock;
    const std::int32_t block = find_block(b);
    auto neighbour = [&](int k, int step, float* value, float* weight) {
      const int at = l[k] + step;
      if (block >= 0 && at >= 0 && at < kBlock) {
        Eigen::Vector3i ln = l;
        ln[k] = at;
        const std::size_t i = static_cast<std::size_t>(local_index(ln));
        const float* values = block_values(static_cast<std::size_t>(block));
        *value = values[i];
        *weight = values[kBlockVoxels + i];
      } else {
        lookup(v + step * Eigen::Vector3i::Unit(k), value, weight);
      }
    };
    Eigen::Vector3f g = Eigen::Vector3f::Zero();
    for (int k = 0; k < 3; ++k) {
      float d_plus = 0, w_plus = 0, d_minus = 0, w_minus = 0;
      neighbour(k, 1, &d_plus, &w_plus);
      neighbour(k, -1, &d_minus, &w_minus);
      const bool plus = w_plus >= min_weight, minus = w_minus >= min_weight;
      if (plus && minus)
        g[k] = 0.5f * (d_plus - d_minus);
      else if (plus)
        g[k] = d_plus - d;
      else if (minus)
        g[k] = d - d_minus;
    }
    return g;
  };
  std::vector<BlockTriangles> per_block(block_coord_.size());
  parallel_for(block_coord_.size(), parallelism, [&](std::size_t block) {
    BlockTriangles& out = per_block[block];
    std::unordered_map<std::uint64_t, int> local;  // key -> index into out.keys
    const Eigen::Vector3i origin = block_coord_[block] * kBlock;
    const float* values = block_values(block);
    const float* weights = values + kBlockVoxels;
    std::array<float, 8> d{}, w{};
    std::array<Eigen::Vector3f, 8> p;
    for (int i = 0; i < kBlockVoxels; ++i) {
      const Eigen::Vector3i l = local_voxel(i);
      const Eigen::Vector3i v = origin + l;
      const bool within = (l.array() < kBlock - 1).all();  // all eight corners in this block
      std::array<bool, 8> usable{};
      bool negative = false, positive = false;
      for (int c = 0; c < 8; ++c) {
        if (within) {
          const int j = i + (c & 1) + ((c >> 1) & 1) * kBlock + ((c >> 2) & 1) * kBlock * kBlock;
          d[c] = values[j];
          w[c] = weights[j];
        } else {
          lookup(v + corner_offset(c), &d[c], &w[c]);
        }
        usable[c] = w[c] >= min_weight;
        if (usable[c]) (d[c] < 0 ? negative : positive) = true;
      }
      if (!negative || !positive) continue;
      for (int c = 0; c < 8; ++c) p[c] = center_W(v + corner_offset(c)).cast<float>();
      for (const auto& tet : kTetrahedra) {
        if (!(usable[tet[0]] && usable[tet[1]] && usable[tet[2]] && usable[tet[3]])) continue;
        std::array<int, 4> in{}, out_c{};
        int n_in = 0, n_out = 0;
        for (int c : tet) (d[c] < 0 ? in[n_in++] : out_c[n_out++]) = c;
        if (n_in == 0 || n_out == 0) continue;
        // A crossing between two values both at the band's edge says only that the surface is
        // somewhere between (the back of a part thinner than the band, or the band's fringe):
        // no vertex there.
        bool vague = false;
        for (int a = 0; a < n_in; ++a)
          for (int b = 0; b < n_out; ++b)
            vague = vague || (d[in[a]] <= -1.0f && d[out_c[b]] >= 1.0f);
        if (vague) continue;
        // The vertex on edge (a, b): from its lower corner, so both cubes that share the edge
        // compute the same point. A crossing within a thousandth of an edge of a voxel is that
        // voxel's one vertex, whichever edge finds it (apart, the vertices of its edges would
        // round to one point and fold their triangles, leaving holes); the triangles it folds
        // are dropped at the merge.
        struct Corner {
          std::uint64_t key;
          Eigen::Vector3f point;
          int lo, hi;  // the edge's corners; lo == hi for a vertex on a voxel
          float t;
        };
        auto corner = [&](int a, int b) {
          constexpr float kSnap = 1e-3f;
          const int lo = (a & b) == a ? a : b, hi = lo == a ? b : a;
          const float t = d[lo] / (d[lo] - d[hi]);
          if (t < kSnap || t > 1 - kSnap) {
            const int at = t < kSnap ? lo : hi;
            return Corner{edge_key(v + corner_offset(at), 0), p[at], at, at, 0.0f};
          }
          return Corner{edge_key(v + corner_offset(lo), hi & ~lo), p[lo] + t * (p[hi] - p[lo]), lo,
                        hi, t};
        };
        // The vertex's index in the block, made (with the field's gradient there) on first use.
        auto emit = [&](const Corner& c) {
          const auto [it, added] = local.try_emplace(c.key, static_cast<int>(out.keys.size()));
          out.corners.push_back(it->second);
          if (!added) return;  // the same key gives the same point and normal
          out.keys.push_back(c.key);
          out.points.push_back(c.point);
          out.normals.push_back(c.lo == c.hi
                                    ? gradient(v + corner_offset(c.lo), d[c.lo])
                                    : (1 - c.t) * gradient(v + corner_offset(c.lo), d[c.lo]) +
                                          c.t * gradient(v + corner_offset(c.hi), d[c.hi]));
        };
        // Counter-clockwise seen from the free side: the normal towards the positive corners.
        Eigen::Vector3f mean_in = Eigen::Vector3f::Zero(), mean_out = Eigen::Vector3f::Zero();
        for (int c : tet) (d[c] < 0 ? mean_in : mean_out) += p[c];
        const Eigen::Vector3f towards_free = mean_out / n_out - mean_in / n_in;
        auto triangle = [&](Corner a, Corner b, Corner c) {
          if ((b.point - a.point).cross(c.point - a.point).dot(towards_free) < 0) std::swap(b, c);
          emit(a);
          emit(b);
          emit(c);
        };
        if (n_in == 1 || n_out == 1) {
          const int apex = n_in == 1 ? in[0] : out_c[0];
          const std::array<int, 3>& others = n_in == 1
                                                 ? std::array<int, 3>{out_c[0], out_c[1], out_c[2]}
                                                 : std::array<int, 3>{in[0], in[1], in[2]};
          triangle(corner(apex, others[0]), corner(apex, others[1]), corner(apex, others[2]));
        } else {  // two inside (a, b), two outside (c, e): the quad a-c, a-e, b-e, b-c
          const Corner ac = corner(in[0], out_c[0]), ae = corner(in[0], out_c[1]);
          const Corner be = corner(in[1], out_c[1]), bc = corner(in[1], out_c[0]);
          triangle(ac, ae, be);
          triangle(ac, be, bc);
        }
      }
    }
  });

  // Merged in block order: a vertex is numbered where its edge first appears (each block's
  // vertices are in the order its triangles first use them), so a vertex meets this one map
  // once a block that uses it, not once a triangle corner.
  FusedSurface surface;
  std::unordered_map<std::uint64_t, int> vertex_of;
  std::vector<Eigen::Vector3f> vertices, normals;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> global;
  std::size_t keys = 0, corners = 0;
  for (const BlockTriangles& block : per_block)
    keys += block.keys.size(), corners += block.corners.size();
  vertex_of.reserve(keys);
  vertices.reserve(keys);
  normals.reserve(keys);
  triangles.reserve(corners / 3);
  for (const BlockTriangles& block : per_block) {
    global.resize(block.keys.size());
    for (std::size_t i = 0; i < block.keys.size(); ++i) {
      const auto [it, added] =
          vertex_of.try_emplace(block.keys[i], static_cast<int>(vertices.size()));
      if (added) {
        vertices.push_back(block.points[i]);
        normals.push_back(block.normals[i]);
      }
      global[i] = it->second;
    }
    for (std::size_t t = 0; t < block.corners.size(); t += 3) {
      Eigen::Vector3i tri;
      for (int k = 0; k < 3; ++k) tri[k] = global[static_cast<std::size_t>(block.corners[t + k])];
      const Eigen::Vector3f n =
          (vertices[tri[1]] - vertices[tri[0]]).cross(vertices[tri[2]] - vertices[tri[0]]);
      if (tri[0] != tri[1] && tri[1] != tri[2] && tri[2] != tri[0] && n.squaredNorm() > 0)
        triangles.push_back(tri);
    }
  }
  surface.mesh.vertices.resize(3, static_cast<Eigen::Index>(vertices.size()));
  for (std::size_t i = 0; i < vertices.size(); ++i)
    surface.mesh.vertices.col(static_cast<Eigen::Index>(i)) = vertices[i];
  surface.mesh.triangles.resize(3, static_cast<Eigen::Index>(triangles.size()));
  // The field's gradient where it has one; where not, the triangles' area-weighted normals.
  Eigen::Matrix3Xf by_area = Eigen::Matrix3Xf::Zero(3, static_cast<Eigen::Index>(vertices.size()));
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const Eigen::Vector3i& tri = triangles[t];
    surface.mesh.triangles.col(static_cast<Eigen::Index>(t)) = tri;
    const Eigen::Vector3f n =
        (vertices[tri[1]] - vertices[tri[0]]).cross(vertices[tri[2]] - vertices[tri[0]]);
    for (int k = 0; k < 3; ++k) by_area.col(tri[k]) += n;
  }
  surface.normals.resize(3, static_cast<Eigen::Index>(vertices.size()));
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Index c = static_cast<Eigen::Index>(i);
    const Eigen::Vector3f n =
        normals[i].squaredNorm() > 0 ? normals[i] : Eigen::Vector3f(by_area.col(c));
    surface.normals.col(c) =
        n.squaredNorm() > 0 ? Eigen::Vector3f(n.normalized()) : Eigen::Vector3f::Zero();
  }
  return surface;
}

}  // namespace insitu
