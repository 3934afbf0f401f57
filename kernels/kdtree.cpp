#include "kernels/kdtree.h"

#include <algorithm>
#include <cassert>

namespace insitu {

namespace {

float squared_distance(const float* p, const float* q) {
  const float dx = p[0] - q[0];
  const float dy = p[1] - q[1];
  const float dz = p[2] - q[2];
  return dx * dx + dy * dy + dz * dz;
}

// (d2, index) lexicographic order: the tie-break every query and reference shares.
bool closer(float d2_a, std::uint32_t a, float d2_b, std::uint32_t b) {
  return d2_a < d2_b || (d2_a == d2_b && a < b);
}

// Inserts (d2, index) into the sorted arrays of length `count` (capacity k); keeps the k best.
void insert_sorted(std::size_t k, std::size_t* count, std::uint32_t* indices, float* d2s,
                   float d2, std::uint32_t index) {
  std::size_t pos = *count < k ? *count : k - 1;
  while (pos > 0 && closer(d2, index, d2s[pos - 1], indices[pos - 1])) {
    if (pos < k) { d2s[pos] = d2s[pos - 1]; indices[pos] = indices[pos - 1]; }
    --pos;
  }
  d2s[pos] = d2;
  indices[pos] = index;
  if (*count < k) ++*count;
}

}  // namespace

void KdTree::build(std::size_t n, const float* xyz, int leaf_size) {
  assert(leaf_size >= 1);
  assert(n < static_cast<std::size_t>(kNone));
  const std::size_t leaf = static_cast<std::size_t>(std::max(leaf_size, 1));
  depth_ = 0;
  while (((n + (std::size_t{1} << depth_) - 1) >> depth_) > leaf) ++depth_;
  first_leaf_ = (std::uint32_t{1} << depth_) - 1;
  nodes_.resize((std::size_t{1} << (depth_ + 1)) - 1);
  index_.resize(n);
  for (std::size_t i = 0; i < n; ++i) index_[i] = static_cast<std::uint32_t>(i);
  if (n > 0) build_node(0, 0, static_cast<std::uint32_t>(n), 0, xyz);
  x_.resize(n);
  y_.resize(n);
  z_.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    const float* p = xyz + 3 * static_cast<std::size_t>(index_[j]);
    x_[j] = p[0];
    y_[j] = p[1];
    z_[j] = p[2];
  }
}

void KdTree::build_node(std::uint32_t id, std::uint32_t begin, std::uint32_t end, int depth,
                        const float* xyz) {
  Node& node = nodes_[id];
  node.begin = begin;
  node.end = end;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  for (int a = 0; a < 3; ++a) { node.lo[a] = kInf; node.hi[a] = -kInf; }
  for (std::uint32_t j = begin; j < end; ++j) {
    const float* p = xyz + 3 * static_cast<std::size_t>(index_[j]);
    for (int a = 0; a < 3; ++a) {
      node.lo[a] = std::min(node.lo[a], p[a]);
      node.hi[a] = std::max(node.hi[a], p[a]);
    }
  }
  if (depth == depth_) return;
  int axis = 0;
  float extent = -1.0f;
  for (int a = 0; a < 3; ++a) {
    const float e = end > begin ? node.hi[a] - node.lo[a] : 0.0f;
    if (e > extent) { extent = e; axis = a; }
  }
  const std::uint32_t mid = begin + (end - begin) / 2;
  if (end - begin > 1) {
    std::nth_element(index_.begin() + begin, index_.begin() + mid, index_.begin() + end,
                     [xyz, axis](std::uint32_t a, std::uint32_t b) {
                       const float va = xyz[3 * static_cast<std::size_t>(a) + axis];
                       const float vb = xyz[3 * static_cast<std::size_t>(b) + axis];
                       return va < vb || (va == vb && a < b);
                     });
  }
  build_node(2 * id + 1, begin, mid, depth + 1, xyz);
  build_node(2 * id + 2, mid, end, depth + 1, xyz);
}

bool KdTree::nearest_squared(const float* query, float max_distance2_m2, std::uint32_t* index,
                             float* distance2_m2) const {
  if (index_.empty()) return false;
  const float q[3] = {query[0], query[1], query[2]};
  float best_d2 = max_distance2_m2;
  std::uint32_t best = kNone;
  struct Entry { std::uint32_t node; float d2; };
  Entry stack[kMaxDepth + 2];
  int top = 0;
  stack[top++] = {0, box_distance2(nodes_[0], q)};
  while (top > 0) {
    Entry e = stack[--top];
    if (e.d2 > best_d2) continue;
    std::uint32_t id = e.node;
    // Descend towards the nearer child, leaving the farther one on the stack.
    while (!is_leaf(id)) {
      std::uint32_t near_id = 2 * id + 1;
      std::uint32_t far_id = 2 * id + 2;
      float near_d2 = box_distance2(nodes_[near_id], q);
      float far_d2 = box_distance2(nodes_[far_id], q);
      if (far_d2 < near_d2) { std::swap(near_id, far_id); std::swap(near_d2, far_d2); }
      if (far_d2 <= best_d2) stack[top++] = {far_id, far_d2};
      if (near_d2 > best_d2) { id = kNone; break; }
      id = near_id;
    }
    if (id == kNone) continue;
    const Node& leaf = nodes_[id];
    for (std::uint32_t j = leaf.begin; j < leaf.end; ++j) {
      const float dx = x_[j] - q[0];
      const float dy = y_[j] - q[1];
      const float dz = z_[j] - q[2];
      const float d2 = dx * dx + dy * dy + dz * dz;
      if (d2 < best_d2 || (d2 == best_d2 && index_[j] < best)) {
        best_d2 = d2;
        best = index_[j];
      }
    }
  }
  if (best == kNone) return false;
  *index = best;
  *distance2_m2 = best_d2;
  return true;
}

std::size_t KdTree::knn(const float* query, std::size_t k, std::uint32_t* indices,
                        float* distances2_m2, float max_distance_m) const {
  if (index_.empty() || k == 0) return 0;
  const float q[3] = {query[0], query[1], query[2]};
  const float max_d2 = max_distance_m * max_distance_m;
  std::size_t count = 0;
  auto bound = [&] { return count < k ? max_d2 : distances2_m2[k - 1]; };
  struct Entry { std::uint32_t node; float d2; };
  Entry stack[kMaxDepth + 2];
  int top = 0;
  stack[top++] = {0, box_distance2(nodes_[0], q)};
  while (top > 0) {
    Entry e = stack[--top];
    if (e.d2 > bound()) continue;
    std::uint32_t id = e.node;
    while (!is_leaf(id)) {
      std::uint32_t near_id = 2 * id + 1;
      std::uint32_t far_id = 2 * id + 2;
      float near_d2 = box_distance2(nodes_[near_id], q);
      float far_d2 = box_distance2(nodes_[far_id], q);
      if (far_d2 < near_d2) { std::swap(near_id, far_id); std::swap(near_d2, far_d2); }
      if (far_d2 <= bound()) stack[top++] = {far_id, far_d2};
      if (near_d2 > bound()) { id = kNone; break; }
      id = near_id;
    }
    if (id == kNone) continue;
    const Node& leaf = nodes_[id];
    for (std::uint32_t j = leaf.begin; j < leaf.end; ++j) {
      const float dx = x_[j] - q[0];
      const float dy = y_[j] - q[1];
      const float dz = z_[j] - q[2];
      const float d2 = dx * dx + dy * dy + dz * dz;
      if (count < k ? d2 <= max_d2
                    : closer(d2, index_[j], distances2_m2[k - 1], indices[k - 1])) {
        insert_sorted(k, &count, indices, distances2_m2, d2, index_[j]);
      }
    }
  }
  return count;
}

std::size_t KdTree::radius_search(const float* query, float radius_m, std::size_t capacity,
                                  std::uint32_t* indices, float* distances2_m2) const {
  std::size_t count = 0;
  for_each_in_radius(query, radius_m, [&](std::uint32_t i, float d2, float, float, float) {
    if (count < capacity) {
      indices[count] = i;
      if (distances2_m2 != nullptr) distances2_m2[count] = d2;
    }
    ++count;
  });
  return count;
}

bool nearest_brute_force(std::size_t n, const float* xyz, const float* query, float max_distance_m,
                         std::uint32_t* index, float* distance2_m2) {
  float best_d2 = max_distance_m * max_distance_m;
  std::uint32_t best = KdTree::kNone;
  for (std::size_t i = 0; i < n; ++i) {
    const float d2 = squared_distance(xyz + 3 * i, query);
    // Index order: on a tie the first (smaller) index is kept.
    if (d2 < best_d2 || (d2 == best_d2 && best == KdTree::kNone)) {
      best_d2 = d2;
      best = static_cast<std::uint32_t>(i);
    }
  }
  if (best == KdTree::kNone) return false;
  *index = best;
  *distance2_m2 = best_d2;
  return true;
}

std::size_t knn_brute_force(std::size_t n, const float* xyz, const float* query, std::size_t k,
                            std::uint32_t* indices, float* distances2_m2, float max_distance_m) {
  if (k == 0) return 0;
  const float max_d2 = max_distance_m * max_distance_m;
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float d2 = squared_distance(xyz + 3 * i, query);
    if (d2 > max_d2) continue;
    const auto id = static_cast<std::uint32_t>(i);
    if (count < k || closer(d2, id, distances2_m2[k - 1], indices[k - 1]))
      insert_sorted(k, &count, indices, distances2_m2, d2, id);
  }
  return count;
}

std::size_t radius_search_brute_force(std::size_t n, const float* xyz, const float* query,
                                      float radius_m, std::size_t capacity,
                                      std::uint32_t* indices, float* distances2_m2) {
  const float r2 = radius_m * radius_m;
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float d2 = squared_distance(xyz + 3 * i, query);
    if (d2 > r2) continue;
    if (count < capacity) {
      indices[count] = static_cast<std::uint32_t>(i);
      if (distances2_m2 != nullptr) distances2_m2[count] = d2;
    }
    ++count;
  }
  return count;
}

}  // namespace insitu
