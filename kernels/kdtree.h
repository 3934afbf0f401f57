#pragma once
/// @file
/// KdTree: a static 3-D kd-tree over float points, built once, queried from many threads.
///
/// Layout (no per-node allocation): the tree is a complete binary tree stored implicitly in one
/// flat node array (children of node i are 2i+1 and 2i+2). Each level splits its range of points
/// at the median along the axis of largest extent, down to a fixed depth whose leaves hold at
/// most `leaf_size` points. Each node stores the tight bounding box of its points, which prunes
/// better than split planes. The coordinates are copied in leaf order into three flat arrays
/// (x, y, z), so a leaf is scanned with unit stride.
///
/// Exactness: a query's squared distance is computed as dx*dx + dy*dy + dz*dz in float, in that
/// order, with d = p - q, and ties between equal distances go to the smaller original index, so
/// the results equal those of the brute-force references below bit for bit.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace insitu {

class KdTree {
 public:
  /// Index value meaning "no point" (nothing within the maximum distance).
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  /// Points per leaf: chosen for radius searches of 2-4 cm on range scans (bench/register_bench).
  static constexpr int kDefaultLeafSize = 32;

  KdTree() = default;

  /// Builds the tree over `n` points `xyz` (3 x n floats, xyz interleaved, i.e. the data of a
  /// column-major Eigen::Matrix3Xf), copying them. Reuses the memory of a previous build.
  /// Allocates (this is the build, not a query). Precondition: n < 2^32 - 1, leaf_size >= 1,
  /// finite coordinates. Takes O(n log n).
  void build(std::size_t n, const float* xyz, int leaf_size = kDefaultLeafSize);

  /// Number of points in the tree.
  std::size_t size() const { return index_.size(); }
  bool empty() const { return index_.empty(); }

  /// The nearest point to `query` (3 floats) within `max_distance_m` (inclusive). On success
  /// writes its original index and squared distance (m^2) and returns true; returns false and
  /// leaves the outputs untouched when no point is that close. Thread-safe.
  bool nearest(const float* query, float max_distance_m, std::uint32_t* index,
               float* distance2_m2) const {
    return nearest_squared(query, max_distance_m * max_distance_m, index, distance2_m2);
  }
  /// nearest() with the bound given as a squared distance (m^2, inclusive), used exactly: a
  /// caller that knows a point at squared distance b (computed as this class does) passes b to
  /// prune harder and still gets the same answer.
  bool nearest_squared(const float* query, float max_distance2_m2, std::uint32_t* index,
                       float* distance2_m2) const;

  /// The k nearest points to `query` within `max_distance_m` (inclusive), nearest first (ties
  /// by index). Writes min(k, found) entries into `indices` and `distances2_m2` (each of size k)
  /// and returns that count. Thread-safe.
  std::size_t knn(const float* query, std::size_t k, std::uint32_t* indices,
                  float* distances2_m2,
                  float max_distance_m = std::numeric_limits<float>::infinity()) const;

  /// Radius search: returns the number of points within `radius_m` (inclusive) of `query` and
  /// writes the first min(count, capacity) of them into `indices` and `distances2_m2` (each of
  /// size capacity; `distances2_m2` may be null). Order: the tree's leaf order (deterministic,
  /// not sorted). Call with capacity 0 to count first. Thread-safe.
  std::size_t radius_search(const float* query, float radius_m, std::size_t capacity,
                            std::uint32_t* indices, float* distances2_m2) const;

  /// Calls `visit(index, distance2_m2, x, y, z)` for every point within `radius_m` (inclusive)
  /// of `query`, in leaf order, without storing anything: the fast path for accumulating
  /// statistics over neighbourhoods (normals). Thread-safe if `visit` is.
  template <class Visit>
  void for_each_in_radius(const float* query, float radius_m, Visit&& visit) const;

 private:
  struct Node {
    float lo[3];
    float hi[3];
    std::uint32_t begin;
    std::uint32_t end;
  };

  // Squared distance from q to node's box (0 inside); +inf for an empty node (lo > hi).
  static float box_distance2(const Node& node, const float* q) {
    float d2 = 0.0f;
    for (int a = 0; a < 3; ++a) {
      const float below = node.lo[a] - q[a];
      const float above = q[a] - node.hi[a];
      const float gap = below > 0.0f ? below : (above > 0.0f ? above : 0.0f);
      d2 += gap * gap;
    }
    return d2;
  }
  // Squared distance from q to the farthest corner of node's box.
  static float box_far_distance2(const Node& node, const float* q) {
    float d2 = 0.0f;
    for (int a = 0; a < 3; ++a) {
      const float below = q[a] - node.lo[a];
      const float above = node.hi[a] - q[a];
      const float gap = below > above ? below : above;
      d2 += gap * gap;
    }
    return d2;
  }
  bool is_leaf(std::uint32_t node) const { return node >= first_leaf_; }
  void build_node(std::uint32_t node, std::uint32_t begin, std::uint32_t end, int depth,
                  const float* xyz);

  static constexpr int kMaxDepth = 40;  // stack bound; a 2^32-point tree is 32 deep
  static constexpr std::uint32_t kScanBlock = 64;  // points per block of a radius leaf scan

  std::vector<Node> nodes_;
  std::vector<float> x_, y_, z_;        // coordinates in leaf order
  std::vector<std::uint32_t> index_;    // original index of each leaf-order position
  std::uint32_t first_leaf_ = 0;        // nodes >= first_leaf_ are leaves
  int depth_ = 0;
};

template <class Visit>
void KdTree::for_each_in_radius(const float* query, float radius_m, Visit&& visit) const {
  if (index_.empty()) return;
  const float r2 = radius_m * radius_m;
  const float q[3] = {query[0], query[1], query[2]};
  std::uint32_t stack[kMaxDepth + 2];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const std::uint32_t id = stack[--top];
    const Node& node = nodes_[id];
    if (box_distance2(node, q) > r2) continue;
    if (!is_leaf(id) && box_far_distance2(node, q) > r2) {
      // Depth-first: push the right child first so the left one is visited first.
      stack[top++] = 2 * id + 2;
      stack[top++] = 2 * id + 1;
      continue;
    }
    // A leaf, or a node wholly inside the ball: scan its points (for the latter every test
    // passes; the distance is still computed for the visitor). In blocks: first the distances
    // and a branch-free compaction of the points inside (about half of a leaf's points pass,
    // so a branch per point would be mispredicted often), then the visits.
    for (std::uint32_t b = node.begin; b < node.end; b += kScanBlock) {
      const std::uint32_t e = node.end - b > kScanBlock ? b + kScanBlock : node.end;
      std::uint32_t inside[kScanBlock];
      float inside_d2[kScanBlock];
      std::uint32_t k = 0;
      for (std::uint32_t j = b; j < e; ++j) {
        const float dx = x_[j] - q[0];
        const float dy = y_[j] - q[1];
        const float dz = z_[j] - q[2];
        const float d2 = dx * dx + dy * dy + dz * dz;
        inside[k] = j;
        inside_d2[k] = d2;
        k += d2 <= r2 ? 1u : 0u;
      }
      for (std::uint32_t m = 0; m < k; ++m) {
        const std::uint32_t j = inside[m];
        visit(index_[j], inside_d2[m], x_[j], y_[j], z_[j]);
      }
    }
  }
}

/// Brute-force references (O(n) per query) with exactly the same semantics as the KdTree
/// queries of the same name, over `n` points `xyz` (3 x n, interleaved).
bool nearest_brute_force(std::size_t n, const float* xyz, const float* query, float max_distance_m,
                         std::uint32_t* index, float* distance2_m2);
std::size_t knn_brute_force(std::size_t n, const float* xyz, const float* query, std::size_t k,
                            std::uint32_t* indices, float* distances2_m2,
                            float max_distance_m = std::numeric_limits<float>::infinity());
/// Writes the first min(count, capacity) matches in index order; returns the count.
std::size_t radius_search_brute_force(std::size_t n, const float* xyz, const float* query,
                                      float radius_m, std::size_t capacity,
                                      std::uint32_t* indices, float* distances2_m2);

}  // namespace insitu
