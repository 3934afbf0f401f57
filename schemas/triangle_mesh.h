#pragma once
/// @file
/// TriangleMesh: an indexed triangle mesh, structure of arrays.

#include <Eigen/Core>

namespace insitu {

/// vertices: 3 x V float, metres, in the mesh's own frame (after any scale);
/// triangles: 3 x T int32, vertex indices in [0, V), counter-clockwise seen from outside
/// (the outward normal is (v1 - v0) x (v2 - v0)).
struct TriangleMesh {
  Eigen::Matrix3Xf vertices;
  Eigen::Matrix3Xi triangles;

  int num_vertices() const { return static_cast<int>(vertices.cols()); }
  int num_triangles() const { return static_cast<int>(triangles.cols()); }
};

}  // namespace insitu
