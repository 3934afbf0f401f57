#pragma once
/// @file
/// Where a point cloud's surface ends: the angle criterion of boundary points (as PCL's
/// BoundaryEstimation has it). A point of a sampled surface is on its boundary when its
/// neighbours, projected onto its tangent plane, leave an empty sector wider than a threshold
/// around it: inside the surface they surround it, on its edge they lie on one side.
///
/// The kernels neither allocate (beyond std::execution's own tasks and one angle buffer per
/// chunk) nor throw; the caller checks shapes.

#include <cstddef>
#include <cstdint>

#include "kernels/kdtree.h"
#include "kernels/parallel.h"

namespace insitu {

struct BoundaryRule {
  /// Neighbourhood of a point, metres, > 0. A point within radius_m * cos(max_gap_rad / 2) of a
  /// straight edge of a uniformly sampled surface is a boundary point (its empty sector is
  /// 2 acos(d / radius_m) wide at distance d from the edge).
  float radius_m = 0.015f;
  /// Fewer neighbours than this (the point itself not counted): not judged, too sparse.
  int min_neighbours = 8;
  /// An empty sector wider than this makes a boundary point, radians, in (0, 2 pi). PCL's
  /// default, pi / 2.
  float max_gap_rad = 1.5707964f;
};

/// For each of n query points (query_xyz: 3 x n, each with the unit surface normal in
/// query_normals: 3 x n) the widest empty sector of its neighbours in `tree` (within
/// rule.radius_m, inclusive; points at the query itself are skipped): their offsets are
/// projected onto the tangent frame (u, v) of the normal, u = normal.unitOrthogonal() (Eigen),
/// v = normal x u, and gap_rad[i] is the largest difference of consecutive sorted angles
/// atan2(v.d, u.d), the wrap-around one (2 pi - last + first) included. outward_xyz (3 x n) gets
/// the unit tangent direction of that sector's bisector: the way the surface is missing (the two
/// neighbours that bound the sector decide it; on a jittered 2 mm grid it is within 20 degrees
/// of the true one at most points near an edge, tests/kernels/surface_boundary_test.cpp). With
/// fewer than rule.min_neighbours neighbours gap_rad[i] is 0 and outward is zero. A point is a
/// boundary point iff gap_rad[i] > rule.max_gap_rad. Runs in parallel over the queries;
/// deterministic (the angles are sorted, so the tree's visiting order does not matter).
void surface_boundary(const KdTree& tree, std::size_t n, const float* query_xyz,
                      const float* query_normals, const BoundaryRule& rule,
                      Parallelism parallelism, float* gap_rad, float* outward_xyz);

/// The plain serial reference of surface_boundary(): neighbours by brute force over the m cloud
/// points cloud_xyz (3 x m), angles and frame in double. Equal up to float rounding.
void surface_boundary_reference(std::size_t m, const float* cloud_xyz, std::size_t n,
                                const float* query_xyz, const float* query_normals,
                                const BoundaryRule& rule, float* gap_rad, float* outward_xyz);

}  // namespace insitu
