#pragma once
/// @file
/// Reading meshes (PLY, OBJ, STL, OFF) and writing PLY meshes and point clouds.

#include <filesystem>

#include "schemas/point_set.h"
#include "schemas/triangle_mesh.h"

namespace insitu {

/// Reads a triangle mesh; the format is chosen by the extension (.ply ascii or binary of either
/// endianness, .obj, .stl ascii or binary, .off; case-insensitive). Polygons are fanned into
/// triangles. Vertices are multiplied by `scale`.
/// @throws InputError naming the file (and the line or element) if it is missing, truncated,
///         malformed, has an index out of range, a non-finite coordinate, or no triangle.
TriangleMesh load_mesh(const std::filesystem::path& file, double scale = 1.0);

/// Writes a binary little-endian PLY mesh (float x y z; int vertex_indices lists).
/// Writes to a temporary file in the same folder and renames it into place, so `file` is
/// either absent, unchanged, or complete. @throws std::runtime_error on I/O failure.
void write_ply_mesh(const std::filesystem::path& file, const TriangleMesh& mesh);

/// Writes a binary little-endian PLY point cloud: float x y z, and float nx ny nz when the set
/// has normals, and ushort scan_count when it has counts. Same atomicity as write_ply_mesh.
void write_ply_points(const std::filesystem::path& file, const PointSet& points);

/// Reads a PLY point cloud written by write_ply_points (or any PLY with float/double x y z and
/// optional nx ny nz vertex properties). @throws InputError as load_mesh.
PointSet load_ply_points(const std::filesystem::path& file);

}  // namespace insitu
