#pragma once
/// @file
/// PCA surface normals over radius neighbourhoods.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "kernels/kdtree.h"

namespace insitu {

/// The normal at each of `n` query points `query_xyz` (3 x n floats, interleaved) is the
/// eigenvector of the smallest eigenvalue of the covariance of the tree's points within
/// `radius_m` (metres, inclusive) of the query, flipped to point toward `viewpoint` (same frame
/// as the points; e.g. the scanner position in the world). Writes `normals_xyz` (3 x n, unit
/// vectors) and `ok` (n; 1 where the normal is valid). Where fewer than `min_neighbours`
/// points (the query itself included, if it is in the tree) lie within the radius, writes
/// ok = 0 and a zero normal. The covariance is accumulated in double relative to the query, so
/// it is exact enough at any distance from the origin. Runs in parallel over the queries
/// (std::execution::par); each output depends on its query only, so the result does not depend
/// on the thread count. Neither allocates nor throws.
void pca_normals(const KdTree& tree, std::size_t n, const float* query_xyz, float radius_m,
                 int min_neighbours, const Eigen::Vector3f& viewpoint, float* normals_xyz,
                 std::uint8_t* ok);

/// The plain serial reference of pca_normals(): neighbours by brute force over the `m` cloud
/// points `cloud_xyz` (3 x m), same accumulation. Same outputs, up to float rounding of the
/// summation order (the two visit neighbours in different orders).
void pca_normals_reference(std::size_t m, const float* cloud_xyz, std::size_t n,
                           const float* query_xyz, float radius_m, int min_neighbours,
                           const Eigen::Vector3f& viewpoint, float* normals_xyz,
                           std::uint8_t* ok);

}  // namespace insitu
