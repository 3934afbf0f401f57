#pragma once
/// @file
/// The scene file of contract §2, loaded and validated into config structs.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "schemas/scanner_config.h"
#include "schemas/triangle_mesh.h"

namespace insitu {

/// One primitive or mesh, posed in the world (X_WO: its own frame O in the world W).
struct Shape {
  enum class Kind { kBox, kCylinder, kSphere, kMesh };
  Kind kind = Kind::kBox;
  Pose X_WO = Pose::Identity();
  Eigen::Vector3d box_size_m = Eigen::Vector3d::Zero();  ///< kBox: full extents, centred on O
  double radius_m = 0.0;                                  ///< kCylinder, kSphere
  double height_m = 0.0;                                  ///< kCylinder: along O's z, centred
  std::filesystem::path mesh_file;  ///< kMesh: resolved against the scene file's folder, made
                                    ///< absolute and lexically normal; it existed at loading
  double mesh_scale = 1.0;          ///< kMesh: applied to the vertices before X_WO
  /// kMesh: the triangles of mesh_file (load_mesh(mesh_file, mesh_scale)), in O, already
  /// scaled. Read once, when the scene is loaded; copies of the scene share it, and the
  /// simulator, the clearance check and the surface sampler all take the triangles from here.
  std::shared_ptr<const TriangleMesh> mesh;
  std::string json_path;            ///< where it was declared, e.g. "/objects/2", for messages

  /// kMesh: *mesh. @throws std::logic_error if it was never read (a kMesh Shape built in code
  ///        without mesh_shape()).
  const TriangleMesh& mesh_triangles() const;
};

struct WorkspaceConfig {
  Aabb box;                    ///< the region the map covers, world frame
  double resolution_m = 0.02;  ///< voxel edge
};

struct Scene {
  std::filesystem::path file;  ///< the scene file it was loaded from
  std::string name;
  RobotConfig robot;
  ScannerConfig scanner;
  WorkspaceConfig workspace;
  Aabb object_bbox;
  std::vector<Shape> objects;    ///< ground truth of the object (simulator and scoring only)
  std::vector<Shape> obstacles;  ///< the rest of the true environment
};

/// A kMesh shape of `file` (read now with load_mesh(file, scale)) at X_WO, for scenes built in
/// code (tests, benchmarks); json_path is empty. @throws InputError as load_mesh.
Shape mesh_shape(const std::filesystem::path& file, double scale = 1.0, const Pose& X_WO = Pose::Identity());

/// Loads and validates a scene file: JSON syntax, the JSON Schema schemas/scene.schema.json
/// (unknown keys, types, ranges), then semantic checks (object_bbox inside the workspace,
/// min < max, a preset name or a complete DH table), and reads every mesh file (once: each
/// mesh shape holds its triangles, Shape::mesh).
/// Degrees become radians; absent keys take the defaults of contract §2 (the struct defaults);
/// a preset's home is replaced by "home_deg" if given, an explicit DH table's home is all zeros.
/// @throws InputError naming the file and the JSON path of the first problem (messages of
///         validate_json() and parse_json_text(), and the semantic ones, e.g.
///           /workspace: min must be less than max on every axis, but on y min is 2 and max 1.5
///           /object_bbox: lies outside the workspace (object_bbox [..] .. [..], workspace ...)
///           /scanner/min_range_m: must be less than max_range_m (3 m), got 4
///           /robot/joint_limits_deg/2: lo must be less than hi, got [90, -90]
///           /robot/home_deg/2: 190 deg is outside joint 3's limits [-180, 180] deg
///           /objects/0/mesh/file: mesh file not found, tried "/abs/path/meshes/nope.ply"
///           /objects/0/mesh/file: unsupported mesh format ".xyz" (expected .ply, ...)
///           /objects/0/mesh/file: cannot read "/abs/path/meshes/cut.ply": assimp: REASON
///         and, for an unreadable file, "FILE: cannot open the scene file: no such file").
Scene load_scene(const std::filesystem::path& file);

/// Same, from a JSON text; `file` is used in messages and to resolve mesh paths.
Scene parse_scene(const std::string& json_text, const std::filesystem::path& file);

}  // namespace insitu
