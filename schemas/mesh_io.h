#pragma once
/// @file
/// Reading meshes and point clouds through assimp (PLY, OBJ, STL and OFF, the formats of
/// contract §2, and glTF and COLLADA), and writing the PLY meshes and point clouds insitu
/// outputs.

#include <filesystem>
#include <string>
#include <string_view>

#include "schemas/point_set.h"
#include "schemas/triangle_mesh.h"

namespace insitu {

/// True if `file`'s extension (case-insensitive) is one load_mesh reads: .ply, .obj, .stl, .off,
/// .gltf, .glb, .dae. assimp's other readers are not used (mesh_io.cpp says why).
bool is_mesh_format_supported(const std::filesystem::path& file);

/// Reads every triangle of a mesh file through assimp: all meshes of the file, each posed by
/// its node's transform (the product of the node transforms from the root), flattened into one
/// mesh; a polygon (i0, i1, ..., ik) becomes the fan (i0, ij, ij+1), exact for convex polygons;
/// points and lines are dropped. Vertices with bit-identical positions are merged (STL and OBJ
/// store a vertex per face corner), keeping the first in file order, so a PLY or OFF file
/// without repeated positions keeps its vertex order and its face indices exactly. Vertices are
/// multiplied by `scale` after the node transforms.
/// @throws InputError naming `file` (field empty, or "header" for a PLY header without
///         end_header) if it is missing, of a format assimp does not read, malformed or
///         truncated (assimp's reason, or a face without vertices), has a non-finite coordinate
///         (after scaling), or has no triangle. assimp 5.2 misses some truncations: an ascii
///         PLY cut inside its face list reads, the missing numbers repeating earlier ones.
TriangleMesh load_mesh(const std::filesystem::path& file, double scale = 1.0);

/// The same from a file's bytes in memory; `format` is the file extension without the dot
/// ("ply", "stl", ...) that tells assimp which of its readers (those of
/// is_mesh_format_supported) to try first, `name` names the source in
/// messages. Files that refer to others (an OBJ's .mtl, a .gltf's buffers) cannot find them.
/// @throws InputError naming `name`, as load_mesh.
TriangleMesh load_mesh_from_memory(std::string_view bytes, const std::string& format,
                                   const std::string& name, double scale = 1.0);

/// Writes a binary little-endian PLY mesh (float x y z; int vertex_indices lists).
/// Writes to a temporary file in the same folder and renames it into place, so `file` is
/// either absent, unchanged, or complete. @throws std::runtime_error on I/O failure.
void write_ply_mesh(const std::filesystem::path& file, const TriangleMesh& mesh);
/// The same with float nx ny nz per vertex (`normals`: 3 x num_vertices).
/// @throws std::invalid_argument if normals has another number of columns.
void write_ply_mesh(const std::filesystem::path& file, const TriangleMesh& mesh,
                    const Eigen::Matrix3Xf& normals);

/// Writes a binary little-endian PLY point cloud: float x y z, and float nx ny nz when the set
/// has normals, and ushort scan_count when it has counts. Same atomicity as write_ply_mesh.
void write_ply_points(const std::filesystem::path& file, const PointSet& points);

/// Reads a point cloud. A PLY in write_ply_points's own layout (binary little-endian float
/// x y z, optional float nx ny nz, optional ushort scan_count) is read directly, with its counts,
/// its size checked against the header (assimp would zero-fill a truncated one, drop scan_count
/// and refuse an empty cloud). Any other file goes through assimp: the vertices of all its
/// meshes in file order, with normals when every vertex has one, without counts.
/// @throws InputError naming `file` if it is missing, truncated or malformed (assimp's reason),
///         or has a non-finite coordinate.
PointSet load_ply_points(const std::filesystem::path& file);

/// The same from a file's bytes in memory (assimp is told it is a PLY); `name` names the source
/// in messages.
PointSet load_ply_points_from_memory(std::string_view bytes, const std::string& name);

}  // namespace insitu
