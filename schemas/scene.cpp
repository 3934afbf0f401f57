#include "schemas/scene.h"

#include <algorithm>
#include <memory>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include <nlohmann/json.hpp>

#include "schemas/embedded_schemas.h"
#include "schemas/error.h"
#include "schemas/json_schema.h"
#include "schemas/mesh_io.h"
#include "schemas/pose_json.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The JSON Schema pass has already checked keys, types, array lengths and bounds, so the
// readers below only convert units and check what a schema cannot say (relations between
// values, files on disk). The pose_json.h readers re-check their own shapes anyway.

std::string format_vector(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return s.str();
}

std::string format_number(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

double number(const json& j, const std::string& file, const std::string& json_path) {
  return finite_number_from_json(j, file, json_path);
}

// {"min", "max"} (and whatever else the schema allowed beside them), min < max on every axis.
Aabb box_from_json(const json& j, const std::string& file, const std::string& json_path) {
  Aabb box;
  box.min = vector3_from_json(j.at("min"), file, json_path + "/min");
  box.max = vector3_from_json(j.at("max"), file, json_path + "/max");
  for (int axis = 0; axis < 3; ++axis) {
    if (!(box.min[axis] < box.max[axis])) {
      throw InputError(file, json_path,
                       std::string("min must be less than max on every axis, but on ") +
                           "xyz"[axis] + " min is " + format_number(box.min[axis]) +
                           " and max " + format_number(box.max[axis]));
    }
  }
  return box;
}

BaseStations stations_from_json(const json& j, const std::string& file) {
  BaseStations out;
  const json& bases = j.at("bases");
  for (std::size_t i = 0; i < bases.size(); ++i)
    out.X_WB.push_back(
        pose_from_json_rpy_deg(bases[i], file, "/robot/stations/bases/" + std::to_string(i)));
  if (j.contains("placement_error_m"))
    out.placement_error_m =
        number(j["placement_error_m"], file, "/robot/stations/placement_error_m");
  if (j.contains("placement_error_deg"))
    out.placement_error_rad = deg_to_rad(
        number(j["placement_error_deg"], file, "/robot/stations/placement_error_deg"));
  if (j.contains("relocation_time_s"))
    out.relocation_time_s =
        number(j["relocation_time_s"], file, "/robot/stations/relocation_time_s");
  return out;
}

RobotConfig robot_from_json(const json& j, const std::string& file) {
  RobotConfig robot;
  const bool explicit_table = j.contains("dh");
  if (!explicit_table) {
    const std::string name = j.at("preset").get<std::string>();
    if (!robot_preset(name, &robot)) {
      throw InputError(file, "/robot/preset", "unknown robot preset \"" + name + "\"");
    }
    robot.preset = name;
  } else {
    robot.preset.clear();
    for (std::size_t i = 0; i < 6; ++i) {
      const std::string row_path = "/robot/dh/" + std::to_string(i);
      const json& row = j.at("dh").at(i);
      robot.dh[i].a_m = number(row.at(0), file, row_path + "/0");
      robot.dh[i].d_m = number(row.at(1), file, row_path + "/1");
      robot.dh[i].alpha_rad = deg_to_rad(number(row.at(2), file, row_path + "/2"));
      robot.dh[i].theta_offset_rad = deg_to_rad(number(row.at(3), file, row_path + "/3"));

      const std::string limit_path = "/robot/joint_limits_deg/" + std::to_string(i);
      const json& limit = j.at("joint_limits_deg").at(i);
      const double lo_deg = number(limit.at(0), file, limit_path + "/0");
      const double hi_deg = number(limit.at(1), file, limit_path + "/1");
      if (!(lo_deg < hi_deg)) {
        throw InputError(file, limit_path,
                         "lo must be less than hi, got [" + format_number(lo_deg) + ", " +
                             format_number(hi_deg) + "]");
      }
      robot.joint_limits[i] = {deg_to_rad(lo_deg), deg_to_rad(hi_deg)};

      robot.link_radii_m[i] =
          number(j.at("link_radii_m").at(i), file, "/robot/link_radii_m/" + std::to_string(i));
    }
    robot.home_rad.fill(0.0);  // overridden below by home_deg, checked against the limits
  }

  robot.X_WB = j.contains("base") ? pose_from_json_rpy_deg(j["base"], file, "/robot/base")
                                  : Pose::Identity();
  if (j.contains("stations")) robot.stations = stations_from_json(j["stations"], file);
  robot.joint_noise_rad =
      j.contains("joint_noise_deg")
          ? deg_to_rad(number(j["joint_noise_deg"], file, "/robot/joint_noise_deg"))
          : RobotConfig{}.joint_noise_rad;

  // Six limits in degrees per second (squared), as radians.
  const auto per_joint_deg = [&](const char* key, JointVector* out_rad) {
    if (!j.contains(key)) return;
    for (std::size_t i = 0; i < 6; ++i)
      (*out_rad)[i] = deg_to_rad(
          number(j[key].at(i), file, "/robot/" + std::string(key) + "/" + std::to_string(i)));
  };
  per_joint_deg("joint_speed_limits_deg_s", &robot.rate_limits.velocity_rad_s);
  per_joint_deg("joint_acceleration_limits_deg_s2", &robot.rate_limits.acceleration_rad_s2);
  if (j.contains("speed_scale")) robot.speed_scale = number(j["speed_scale"], file, "/robot/speed_scale");

  if (j.contains("home_deg")) {
    for (std::size_t i = 0; i < 6; ++i) {
      robot.home_rad[i] =
          deg_to_rad(number(j["home_deg"].at(i), file, "/robot/home_deg/" + std::to_string(i)));
    }
  }
  for (std::size_t i = 0; i < 6; ++i) {
    const JointLimit& limit = robot.joint_limits[i];
    const double q = robot.home_rad[i];
    if (q < limit.lo_rad || q > limit.hi_rad) {
      const std::string range = "[" + format_number(rad_to_deg(limit.lo_rad)) + ", " +
                                format_number(rad_to_deg(limit.hi_rad)) + "] deg";
      if (j.contains("home_deg")) {
        throw InputError(file, "/robot/home_deg/" + std::to_string(i),
                         format_number(rad_to_deg(q)) + " deg is outside joint " +
                             std::to_string(i + 1) + "'s limits " + range);
      }
      throw InputError(file, "/robot",
                       "no \"home_deg\" given, and the default home (0 deg) is outside joint " +
                           std::to_string(i + 1) + "'s limits " + range);
    }
  }
  return robot;
}

ScannerConfig scanner_from_json(const json& j, const std::string& file) {
  ScannerConfig s;
  if (j.contains("width")) s.width = j["width"].get<int>();
  if (j.contains("height")) s.height = j["height"].get<int>();
  if (j.contains("fov_deg")) s.fov_rad = deg_to_rad(number(j["fov_deg"], file, "/scanner/fov_deg"));
  if (j.contains("min_range_m")) s.min_range_m = number(j["min_range_m"], file, "/scanner/min_range_m");
  if (j.contains("max_range_m")) s.max_range_m = number(j["max_range_m"], file, "/scanner/max_range_m");
  if (j.contains("noise_sigma_m")) {
    s.noise_sigma_m = number(j["noise_sigma_m"], file, "/scanner/noise_sigma_m");
  }
  if (j.contains("breakdown_angle_deg")) {
    s.breakdown_angle_rad =
        deg_to_rad(number(j["breakdown_angle_deg"], file, "/scanner/breakdown_angle_deg"));
  }
  if (j.contains("mount")) s.X_FS = pose_from_json_rpy_deg(j["mount"], file, "/scanner/mount");
  if (j.contains("scan_time_s")) s.scan_time_s = number(j["scan_time_s"], file, "/scanner/scan_time_s");

  if (!(s.min_range_m < s.max_range_m)) {
    // Point at the key the user wrote (the other one may be a default).
    if (j.contains("min_range_m")) {
      throw InputError(file, "/scanner/min_range_m",
                       "must be less than max_range_m (" + format_number(s.max_range_m) +
                           " m), got " + format_number(s.min_range_m));
    }
    throw InputError(file, "/scanner/max_range_m",
                     "must be greater than min_range_m (" + format_number(s.min_range_m) +
                         " m), got " + format_number(s.max_range_m));
  }
  return s;
}

// The message of an InputError from load_mesh without its "FILE: " prefix (and field, if any),
// to be told again under the scene file and the JSON path of the mesh's "file" key.
std::string reason_of(const InputError& e) {
  std::string what = e.what();
  const std::string prefix = e.file().empty() ? std::string() : e.file() + ": ";
  if (what.rfind(prefix, 0) == 0) what.erase(0, prefix.size());
  return what;
}

Shape shape_from_json(const json& j, const std::string& file, const std::string& json_path,
                      const fs::path& scene_dir) {
  Shape shape;
  shape.json_path = json_path;
  if (j.contains("box")) {
    shape.kind = Shape::Kind::kBox;
    shape.box_size_m = vector3_from_json(j["box"].at("size"), file, json_path + "/box/size");
  } else if (j.contains("cylinder")) {
    shape.kind = Shape::Kind::kCylinder;
    shape.radius_m = number(j["cylinder"].at("radius"), file, json_path + "/cylinder/radius");
    shape.height_m = number(j["cylinder"].at("height"), file, json_path + "/cylinder/height");
  } else if (j.contains("sphere")) {
    shape.kind = Shape::Kind::kSphere;
    shape.radius_m = number(j["sphere"].at("radius"), file, json_path + "/sphere/radius");
  } else {
    shape.kind = Shape::Kind::kMesh;
    const json& mesh = j.at("mesh");
    const std::string file_path = json_path + "/mesh/file";
    const fs::path given = fs::path(mesh.at("file").get<std::string>());
    std::error_code ec;
    fs::path resolved = given.is_absolute() ? given : scene_dir / given;
    const fs::path absolute = fs::absolute(resolved, ec);
    if (!ec) resolved = absolute;
    resolved = resolved.lexically_normal();
    if (!is_mesh_format_supported(resolved)) {
      throw InputError(file, file_path,
                       "unsupported mesh format \"" + resolved.extension().string() +
                           "\" (expected .ply, .obj, .stl, .off, .gltf, .glb or .dae)");
    }
    if (!fs::exists(resolved, ec)) {
      throw InputError(file, file_path, "mesh file not found, tried \"" + resolved.string() + "\"");
    }
    if (!fs::is_regular_file(resolved, ec)) {
      throw InputError(file, file_path, "not a regular file: \"" + resolved.string() + "\"");
    }
    shape.mesh_file = resolved;
    if (mesh.contains("scale")) shape.mesh_scale = number(mesh["scale"], file, json_path + "/mesh/scale");
    try {
      shape.mesh = std::make_shared<const TriangleMesh>(load_mesh(resolved, shape.mesh_scale));
    } catch (const InputError& e) {
      throw InputError(file, file_path, "cannot read \"" + resolved.string() + "\": " + reason_of(e));
    }
  }
  if (j.contains("pose")) shape.X_WO = pose_from_json_rpy_deg(j["pose"], file, json_path + "/pose");
  return shape;
}

std::vector<Shape> shapes_from_json(const json& doc, const char* key, const std::string& file,
                                    const fs::path& scene_dir) {
  std::vector<Shape> shapes;
  if (!doc.contains(key)) return shapes;
  const json& list = doc[key];
  for (std::size_t i = 0; i < list.size(); ++i) {
    std::string json_path = "/";
    json_path += key;
    json_path += "/";
    json_path += std::to_string(i);
    shapes.push_back(shape_from_json(list[i], file, json_path, scene_dir));
  }
  return shapes;
}

}  // namespace

const TriangleMesh& Shape::mesh_triangles() const {
  if (!mesh) {
    throw std::logic_error("mesh shape " + (json_path.empty() ? mesh_file.string() : json_path) +
                           " has no triangles: its file was never read (load_scene or mesh_shape)");
  }
  return *mesh;
}

Shape mesh_shape(const std::filesystem::path& file, double scale, const Pose& X_WO) {
  Shape shape;
  shape.kind = Shape::Kind::kMesh;
  shape.X_WO = X_WO;
  shape.mesh_file = file;
  shape.mesh_scale = scale;
  shape.mesh = std::make_shared<const TriangleMesh>(load_mesh(file, scale));
  return shape;
}

Scene parse_scene(const std::string& json_text, const std::filesystem::path& file) {
  const std::string f = file.string();
  const json doc = parse_json_text(json_text, f);
  validate_json(doc, embedded::kSchema_scene, f);

  Scene scene;
  scene.file = file;
  scene.name = doc.at("name").get<std::string>();
  scene.robot = robot_from_json(doc.at("robot"), f);
  if (doc.contains("scanner")) scene.scanner = scanner_from_json(doc["scanner"], f);

  const json& workspace = doc.at("workspace");
  scene.workspace.box = box_from_json(workspace, f, "/workspace");
  if (workspace.contains("resolution_m")) {
    scene.workspace.resolution_m = number(workspace["resolution_m"], f, "/workspace/resolution_m");
  }
  scene.object_bbox = box_from_json(doc.at("object_bbox"), f, "/object_bbox");
  if (!scene.workspace.box.contains(scene.object_bbox)) {
    throw InputError(f, "/object_bbox",
                     "lies outside the workspace (object_bbox " + format_vector(scene.object_bbox.min) +
                         " .. " + format_vector(scene.object_bbox.max) + ", workspace " +
                         format_vector(scene.workspace.box.min) + " .. " +
                         format_vector(scene.workspace.box.max) + ")");
  }

  const fs::path scene_dir = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  scene.objects = shapes_from_json(doc, "objects", f, scene_dir);
  scene.obstacles = shapes_from_json(doc, "obstacles", f, scene_dir);
  return scene;
}

Scene load_scene(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    std::error_code ec;
    throw InputError(file.string(), "",
                     fs::exists(file, ec) ? "cannot open the scene file for reading"
                                          : "cannot open the scene file: no such file");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(file.string(), "", "read error");
  return parse_scene(text.str(), file);
}

}  // namespace insitu
