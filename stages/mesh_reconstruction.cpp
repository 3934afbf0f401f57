// The only translation unit that includes CGAL (17 s and 1 GB to compile): keep it so.
#include "stages/mesh_reconstruction.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include <CGAL/Advancing_front_surface_reconstruction.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <Eigen/Eigenvalues>

#include "schemas/pose.h"  // kPi

namespace insitu {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point3 = Kernel::Point_3;
using Facet = std::array<std::size_t, 3>;

// A vertex or cell base with CGAL's time stamp: handles into a Compact_container compare by
// these creation numbers instead of by address (CGAL::Time_stamper), so the triangulation's
// and the advancing front's ordered containers of handles do not depend on where the heap
// put the elements.
template <class Base>
struct TimeStamped : Base {
  template <class Tds2>
  struct Rebind_TDS {
    using Other = TimeStamped<typename Base::template Rebind_TDS<Tds2>::Other>;
  };
  using Has_timestamp = CGAL::Tag_true;
  using Base::Base;

  std::size_t time_stamp() const { return time_stamp_; }
  void set_time_stamp(const std::size_t& stamp) { time_stamp_ = stamp; }

 private:
  std::size_t time_stamp_ = std::size_t(-1);
};

using VertexBase = CGAL::Advancing_front_surface_reconstruction_vertex_base_3<
    Kernel, TimeStamped<CGAL::Triangulation_vertex_base_3<Kernel>>>;
using CellBase = CGAL::Advancing_front_surface_reconstruction_cell_base_3<
    Kernel, TimeStamped<CGAL::Delaunay_triangulation_cell_base_3<Kernel>>>;
using Triangulation =
    CGAL::Delaunay_triangulation_3<Kernel, CGAL::Triangulation_data_structure_3<VertexBase, CellBase>>;
// The advancing front's queue entry: (priority, the border edge's record).
using FrontEntry = Triangulation::Vertex::Radius_ptr_type;

}  // namespace
}  // namespace insitu

// The advancing front keeps its border edges in a std::set<FrontEntry> ordered by std::less,
// which breaks equal priorities by the records' addresses. Equal priorities are common: an ear
// facet is the best candidate of both border edges it shares. Here they are broken by the
// edge's two vertex ids (the points' indices; a border edge has one record, whose edge stays
// the same while it is queued), then by address only for two records of one edge.
template <>
struct std::less<insitu::FrontEntry> {
  bool operator()(const insitu::FrontEntry& a, const insitu::FrontEntry& b) const {
    if (a.first < b.first) return true;
    if (b.first < a.first) return false;
    const auto ka = edge_key(*a.second), kb = edge_key(*b.second);
    if (ka != kb) return ka < kb;
    return std::less<const void*>()(a.second, b.second);
  }

 private:
  template <class IoEdge>
  static std::pair<std::size_t, std::size_t> edge_key(const IoEdge& io) {
    const auto& edge = io.first.first;  // (cell, i, j): the edge from vertex i to vertex j
    const std::size_t u = edge.first->vertex(edge.second)->id();
    const std::size_t v = edge.first->vertex(edge.third)->id();
    return {std::min(u, v), std::max(u, v)};
  }
};

namespace insitu {
namespace {

// CGAL's default priority (the radius of the smallest Delaunay sphere through the facet), but a
// facet whose perimeter exceeds the bound is never taken (CGAL's "infinity" means rejected).
struct BoundedPerimeterPriority {
  double max_perimeter_m = 0.0;  // 0: no bound

  template <class AdvancingFront, class CellHandle>
  double operator()(const AdvancingFront& adv, CellHandle& c, const int& index) const {
    if (max_perimeter_m > 0.0) {
      const Point3& a = c->vertex((index + 1) % 4)->point();
      const Point3& b = c->vertex((index + 2) % 4)->point();
      const Point3& d = c->vertex((index + 3) % 4)->point();
      const double perimeter = std::sqrt(CGAL::squared_distance(a, b)) +
                               std::sqrt(CGAL::squared_distance(b, d)) +
                               std::sqrt(CGAL::squared_distance(d, a));
      if (perimeter > max_perimeter_m) return adv.infinity();
    }
    return adv.smallest_radius_delaunay_sphere(c, index);
  }
};

// Packs a cell's integer coordinates (21 bits each, two's complement wrapped) into one key.
// Wrapping can only make distinct far-apart cells share a key, which costs a few extra
// distance tests, never a wrong answer (the distance test decides).
std::uint64_t cell_key(std::int64_t i, std::int64_t j, std::int64_t k) {
  constexpr std::uint64_t kMask = (1u << 21) - 1;
  return (static_cast<std::uint64_t>(i) & kMask) | ((static_cast<std::uint64_t>(j) & kMask) << 21) |
         ((static_cast<std::uint64_t>(k) & kMask) << 42);
}

enum class Spread { kSolid, kPlanar, kLinear };

// Collinear or coplanar point sets make CGAL's 3-D Delaunay triangulation lower-dimensional
// (and its 2-D fallback loops over collinear points without bound), so they are caught here.
Spread spread_of(const std::vector<Point3>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Point3& p : points) mean += Eigen::Vector3d(p.x(), p.y(), p.z());
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Point3& p : points) {
    const Eigen::Vector3d d = Eigen::Vector3d(p.x(), p.y(), p.z()) - mean;
    cov += d * d.transpose();
  }
  const Eigen::Vector3d lambda = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
  constexpr double kFlat = 1e-10;  // variance ratio: a 1 m patch 10 um thick
  if (!(lambda[1] > kFlat * lambda[2])) return Spread::kLinear;
  if (!(lambda[0] > kFlat * lambda[2])) return Spread::kPlanar;
  return Spread::kSolid;
}

constexpr int kSmoothingPasses = 2;

// One directed edge of a triangle, keyed by its undirected vertex pair.
struct EdgeUse {
  std::uint64_t key;    // (min << 32) | max
  std::uint32_t tri;
  bool forward;         // the triangle runs min -> max
};

std::vector<EdgeUse> edge_uses(const std::vector<Facet>& tris) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * tris.size());
  for (std::uint32_t t = 0; t < tris.size(); ++t) {
    for (int e = 0; e < 3; ++e) {
      const auto a = static_cast<std::uint64_t>(tris[t][e]);
      const auto b = static_cast<std::uint64_t>(tris[t][(e + 1) % 3]);
      uses.push_back({(std::min(a, b) << 32) | std::max(a, b), t, a < b});
    }
  }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.key != y.key ? x.key < y.key : x.tri < y.tri;
  });
  return uses;
}

Eigen::Vector3d point_of(const Point3& p) { return {p.x(), p.y(), p.z()}; }

}  // namespace

const char* to_string(MeshStatus status) {
  switch (status) {
    case MeshStatus::kOk: return "ok";
    case MeshStatus::kTooFewPoints: return "too_few_points";
    case MeshStatus::kDegenerate: return "degenerate";
    case MeshStatus::kNoSurface: return "no_surface";
  }
  return "unknown";
}

bool MeshConfig::is_valid(std::string* error) const {
  auto fail = [error](const char* key, const char* what) {
    if (error != nullptr) *error = std::string(key) + ": " + what;
    return false;
  };
  if (!(spacing_m > 0.0 && std::isfinite(spacing_m))) return fail("spacing_m", "must be > 0");
  if (max_points < 4) return fail("max_points", "must be >= 4");
  if (!(radius_ratio_bound > 0.0)) return fail("radius_ratio_bound", "must be > 0");
  if (!(beta_rad > 0.0 && beta_rad < kPi / 2)) return fail("beta_rad", "must be in (0, pi/2)");
  if (!(smoothing_radius_m >= 0.0 && std::isfinite(smoothing_radius_m)))
    return fail("smoothing_radius_m", "must be >= 0");
  if (!(smoothing_max_variation >= 0.0 && smoothing_max_variation <= 1.0 / 3.0 + 1e-12))
    return fail("smoothing_max_variation", "must be in [0, 1/3]");
  if (!(max_perimeter_spacings >= 0.0)) return fail("max_perimeter_spacings", "must be >= 0");
  if (min_component_triangles < 1) return fail("min_component_triangles", "must be >= 1");
  if (min_points < 4) return fail("min_points", "must be >= 4");
  return true;
}

std::size_t thin_by_spacing(std::size_t n, const float* xyz, double spacing_m,
                            std::vector<std::uint32_t>* kept) {
  kept->clear();
  const double inv = 1.0 / spacing_m;
  const double r2 = spacing_m * spacing_m;
  // Kept points chained per cell: head[cell] is the latest kept point, next_in_cell[k] the one
  // kept before it in the same cell (kNone ends the chain).
  constexpr std::uint32_t kNone = 0xffffffffu;
  std::unordered_map<std::uint64_t, std::uint32_t> head;
  head.reserve(n / 4 + 16);
  std::vector<std::uint32_t> next_in_cell;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = xyz[3 * i], y = xyz[3 * i + 1], z = xyz[3 * i + 2];
    const auto ci = static_cast<std::int64_t>(std::floor(x * inv));
    const auto cj = static_cast<std::int64_t>(std::floor(y * inv));
    const auto ck = static_cast<std::int64_t>(std::floor(z * inv));
    bool near = false;
    for (std::int64_t di = -1; di <= 1 && !near; ++di) {
      for (std::int64_t dj = -1; dj <= 1 && !near; ++dj) {
        for (std::int64_t dk = -1; dk <= 1 && !near; ++dk) {
          const auto it = head.find(cell_key(ci + di, cj + dj, ck + dk));
          if (it == head.end()) continue;
          for (std::uint32_t k = it->second; k != kNone; k = next_in_cell[k]) {
            const std::uint32_t j = (*kept)[k];
            const double dx = xyz[3 * j] - x, dy = xyz[3 * j + 1] - y, dz = xyz[3 * j + 2] - z;
            if (dx * dx + dy * dy + dz * dz < r2) { near = true; break; }
          }
        }
      }
    }
    if (near) continue;
    const auto k = static_cast<std::uint32_t>(kept->size());
    auto [it, inserted] = head.try_emplace(cell_key(ci, cj, ck), k);
    next_in_cell.push_back(inserted ? kNone : it->second);
    it->second = k;
    kept->push_back(static_cast<std::uint32_t>(i));
  }
  return kept->size();
}

MeshReconstructor::MeshReconstructor(const MeshConfig& config, Parallelism parallelism)
    : config_(config), parallelism_(parallelism) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("MeshConfig: " + error);
}

MeshResult reconstruct_mesh(const PointSet& points, const MeshConfig& config) {
  return MeshReconstructor(config).reconstruct(points);
}

MeshResult MeshReconstructor::reconstruct(const PointSet& points) {
  const MeshConfig& config = config_;
  MeshResult result;
  result.input_points = points.size();
  result.spacing_m = config.spacing_m;
  if (points.size() < static_cast<std::size_t>(config.min_points)) return result;

  // 1. Thin, raising the spacing until the point budget holds (density ~ 1 / spacing^2).
  std::vector<std::uint32_t>& kept = kept_;
  const float* xyz = points.xyz().data();
  thin_by_spacing(points.size(), xyz, result.spacing_m, &kept);
  for (int round = 0; round < 8 && kept.size() > static_cast<std::size_t>(config.max_points); ++round) {
    result.spacing_m *= 1.02 * std::sqrt(static_cast<double>(kept.size()) / config.max_points);
    thin_by_spacing(points.size(), xyz, result.spacing_m, &kept);
  }
  result.used_points = kept.size();
  if (kept.size() < static_cast<std::size_t>(config.min_points)) return result;

  // 2. Smooth: each kept point onto the plane fitted to all the model's points near it.
  smoothed_.resize(3, static_cast<Eigen::Index>(kept.size()));
  for (std::size_t k = 0; k < kept.size(); ++k) smoothed_.col(static_cast<Eigen::Index>(k)) = points.xyz().col(kept[k]);
  if (config.smoothing_radius_m > 0.0) {
    tree_.build(points.size(), xyz);
    const auto radius_m = static_cast<float>(std::max(config.smoothing_radius_m, 2.0 * result.spacing_m));
    const double max_variation = config.smoothing_max_variation;
    parallel_for(kept.size(), parallelism_, [&](std::size_t k) {
      const Eigen::Vector3d p = points.xyz().col(kept[k]).cast<double>();
      Eigen::Vector3d centre = p;
      // Fit, project, and fit again around the projection: a ball centred off the surface
      // (on a noisy point) takes in more of the points on its own side, which biases the first
      // plane toward the point; re-centring on the projection removes most of that bias.
      for (int pass = 0; pass < kSmoothingPasses; ++pass) {
        const Eigen::Vector3f q = centre.cast<float>();
        // Moments relative to the centre, in double: exact enough anywhere in the workspace.
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        Eigen::Matrix3d sum_outer = Eigen::Matrix3d::Zero();
        int count = 0;
        tree_.for_each_in_radius(q.data(), radius_m, [&](std::uint32_t, float, float x, float y, float z) {
          const Eigen::Vector3d d(double(x) - q.x(), double(y) - q.y(), double(z) - q.z());
          sum += d;
          sum_outer += d * d.transpose();
          ++count;
        });
        constexpr int kMinNeighbours = 6;  // a plane through fewer is mostly noise
        if (count < kMinNeighbours) break;
        const Eigen::Vector3d mean = sum / count;
        const Eigen::Matrix3d cov = sum_outer / count - mean * mean.transpose();
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
        const Eigen::Vector3d lambda = eig.eigenvalues();
        // Not a plane (an edge or a corner): leave the point where it is (now).
        if (!(lambda[0] <= max_variation * lambda.sum())) break;
        const Eigen::Vector3d n = eig.eigenvectors().col(0);
        const Eigen::Vector3d mean_W = q.cast<double>() + mean;
        centre = p + (mean_W - p).dot(n) * n;  // p onto the plane through mean_W
      }
      smoothed_.col(static_cast<Eigen::Index>(k)) = centre.cast<float>();
    });
  }

  std::vector<Point3> cgal_points;
  cgal_points.reserve(kept.size());
  for (Eigen::Index k = 0; k < smoothed_.cols(); ++k)
    cgal_points.emplace_back(smoothed_(0, k), smoothed_(1, k), smoothed_(2, k));
  if (spread_of(cgal_points) != Spread::kSolid) {
    result.status = MeshStatus::kDegenerate;
    return result;
  }

  // 3. Advancing front. Facet indices are positions in cgal_points.
  std::vector<Facet> tris;
  BoundedPerimeterPriority priority{config.max_perimeter_spacings * result.spacing_m};
  {
    std::vector<std::pair<Point3, std::size_t>> indexed;  // the vertex ids are the indices
    indexed.reserve(cgal_points.size());
    for (std::size_t i = 0; i < cgal_points.size(); ++i) indexed.emplace_back(cgal_points[i], i);
    Triangulation dt(indexed.begin(), indexed.end());
    CGAL::Advancing_front_surface_reconstruction<Triangulation, BoundedPerimeterPriority> front(dt, priority);
    front.run(config.radius_ratio_bound, config.beta_rad);
    CGAL::write_triple_indices(std::back_inserter(tris), front);
  }
  // CGAL lists the facets in an order that follows the heap even with time stamps; the
  // orientation is decided below. So each facet as its ascending indices, in sorted order.
  for (Facet& f : tris) std::sort(f.begin(), f.end());
  std::sort(tris.begin(), tris.end());

  // 4. Components over manifold edges (exactly two triangles), oriented consistently by a
  //    breadth-first walk: across a shared edge the two triangles must run it in opposite
  //    directions. The advancing front yields a manifold, but this does not rely on its order.
  const std::vector<EdgeUse> uses = edge_uses(tris);
  std::vector<std::vector<std::pair<std::uint32_t, bool>>> neighbours(tris.size());  // (tri, same dir)
  for (std::size_t a = 0; a < uses.size();) {
    std::size_t b = a;
    while (b < uses.size() && uses[b].key == uses[a].key) ++b;
    if (b - a == 2) {
      const bool same = uses[a].forward == uses[a + 1].forward;
      neighbours[uses[a].tri].push_back({uses[a + 1].tri, same});
      neighbours[uses[a + 1].tri].push_back({uses[a].tri, same});
    }
    a = b;
  }
  constexpr int kUnvisited = -1;
  std::vector<int> component(tris.size(), kUnvisited);
  std::vector<std::uint8_t> flip(tris.size(), 0);
  std::vector<std::vector<std::uint32_t>> members;
  std::vector<std::uint32_t> queue;
  for (std::uint32_t seed = 0; seed < tris.size(); ++seed) {
    if (component[seed] != kUnvisited) continue;
    const int c = static_cast<int>(members.size());
    members.emplace_back();
    component[seed] = c;
    queue.assign(1, seed);
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::uint32_t t = queue[q];
      members[c].push_back(t);
      for (const auto& [u, same] : neighbours[t]) {
        if (component[u] != kUnvisited) continue;
        component[u] = c;
        flip[u] = static_cast<std::uint8_t>(flip[t] ^ (same ? 1 : 0));
        queue.push_back(u);
      }
    }
  }

  // 5. Outward per component: the mean normal of the points, where given, else away from the
  //    component's centroid, decides the sign.
  const bool with_normals = points.has_normals();
  std::vector<std::uint8_t> keep_tri(tris.size(), 0);
  for (auto& tris_of : members) {
    if (tris_of.size() < static_cast<std::size_t>(config.min_component_triangles)) continue;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (std::uint32_t t : tris_of)
      for (int v = 0; v < 3; ++v) centroid += point_of(cgal_points[tris[t][v]]);
    centroid /= 3.0 * static_cast<double>(tris_of.size());
    double outward = 0.0;
    for (std::uint32_t t : tris_of) {
      const Eigen::Vector3d a = point_of(cgal_points[tris[t][0]]);
      const Eigen::Vector3d b = point_of(cgal_points[tris[t][1]]);
      const Eigen::Vector3d c = point_of(cgal_points[tris[t][2]]);
      Eigen::Vector3d area_normal = (b - a).cross(c - a);
      if (flip[t]) area_normal = -area_normal;
      Eigen::Vector3d side;
      if (with_normals) {
        side = Eigen::Vector3d::Zero();
        for (int v = 0; v < 3; ++v) side += points.normals().col(kept[tris[t][v]]).cast<double>();
      } else {
        side = (a + b + c) / 3.0 - centroid;
      }
      outward += area_normal.dot(side);
    }
    const bool reverse = outward < 0.0;
    if (reverse) ++result.flipped_components;
    for (std::uint32_t t : tris_of) {
      flip[t] = static_cast<std::uint8_t>(flip[t] ^ (reverse ? 1 : 0));
      keep_tri[t] = 1;
    }
    ++result.components;
  }

  // 6. Compact: only referenced points become vertices, in input order.
  std::vector<std::int32_t> vertex_of(cgal_points.size(), -1);
  std::size_t num_tris = 0;
  for (std::size_t t = 0; t < tris.size(); ++t) {
    if (!keep_tri[t]) continue;
    ++num_tris;
    for (int v = 0; v < 3; ++v) vertex_of[tris[t][v]] = 0;
  }
  if (num_tris == 0) {
    result.status = MeshStatus::kNoSurface;
    return result;
  }
  int num_vertices = 0;
  for (auto& v : vertex_of)
    if (v == 0) v = num_vertices++;
  result.mesh.vertices.resize(3, num_vertices);
  for (std::size_t i = 0; i < cgal_points.size(); ++i)
    if (vertex_of[i] >= 0) result.mesh.vertices.col(vertex_of[i]) = smoothed_.col(static_cast<Eigen::Index>(i));
  result.mesh.triangles.resize(3, static_cast<Eigen::Index>(num_tris));
  Eigen::Index col = 0;
  for (std::size_t t = 0; t < tris.size(); ++t) {
    if (!keep_tri[t]) continue;
    const int a = vertex_of[tris[t][0]], b = vertex_of[tris[t][1]], c = vertex_of[tris[t][2]];
    result.mesh.triangles.col(col++) = flip[t] ? Eigen::Vector3i(a, c, b) : Eigen::Vector3i(a, b, c);
  }
  for (std::size_t a = 0; a < uses.size();) {
    std::size_t b = a;
    int kept_uses = 0;
    for (; b < uses.size() && uses[b].key == uses[a].key; ++b) kept_uses += keep_tri[uses[b].tri];
    if (kept_uses == 1) ++result.boundary_edges;
    a = b;
  }
  result.status = MeshStatus::kOk;
  return result;
}

MeshStage::MeshStage(const MeshConfig& config, MeshStageBuffers buffers, Parallelism parallelism)
    : names_(std::move(buffers)), reconstructor_(config, parallelism) {}

void MeshStage::run(BufferStore& buffers) {
  const PointSet& model = buffers.get(names_.model);
  buffers.get(names_.mesh) = reconstructor_.reconstruct(model);
}

}  // namespace insitu
