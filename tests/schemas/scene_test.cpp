// Scene files (contract §2): a full scene parses into the expected values, the defaults agree
// with the JSON Schema and the contract, and every kind of mistake is reported with the file
// name and the JSON path (or line) of the problem.

#include "schemas/scene.h"

#include <cmath>
#include <fstream>
#include <regex>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "schemas/embedded_schemas.h"
#include "schemas/error.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kTol = 1e-12;

void write_text(const fs::path& file, const std::string& text) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << file;
}

// A tetrahedron in OFF format.
constexpr const char* kTetrahedronOff =
    "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

// Every key of contract §2 with a non-default value, every shape kind, a relative mesh path.
constexpr const char* kFullScene = R"({
  "name": "test scene",
  "robot": {
    "preset": "ur10e",
    "base": {"xyz": [1.0, 2.0, 3.0], "rpy_deg": [0, 0, 90]},
    "home_deg": [10, -90, 45, -30, 90, 180],
    "joint_noise_deg": 0.1
  },
  "scanner": {
    "width": 320, "height": 240, "fov_deg": 60,
    "min_range_m": 0.1, "max_range_m": 2.5, "noise_sigma_m": 0.002,
    "breakdown_angle_deg": 80,
    "mount": {"xyz": [0, 0, 0.05], "rpy_deg": [0, 0, 180]}
  },
  "workspace": {"min": [-1, -1.5, -0.1], "max": [2, 1.5, 2], "resolution_m": 0.05},
  "object_bbox": {"min": [0.4, -0.3, 0.0], "max": [1.0, 0.3, 0.8]},
  "objects": [
    {"box": {"size": [0.1, 0.2, 0.3]}, "pose": {"xyz": [0.7, 0.0, 0.15], "rpy_deg": [90, 0, 90]}},
    {"cylinder": {"radius": 0.05, "height": 0.4}},
    {"sphere": {"radius": 0.07}, "pose": {"xyz": [0.6, 0.1, 0.5]}},
    {"mesh": {"file": "meshes/tet.off", "scale": 0.5}, "pose": {"rpy_deg": [0, 0, 45]}}
  ],
  "obstacles": [
    {"box": {"size": [3, 3, 0.02]}, "pose": {"xyz": [0.5, 0, -0.01]}}
  ]
})";

class SceneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("insitu_scene_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    write_text(dir_ / "meshes" / "tet.off", kTetrahedronOff);
    scene_file_ = dir_ / "scene_under_test.json";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Parses `doc` as if read from scene_file_ (mesh paths resolve against dir_).
  Scene parse(const json& doc) const { return parse_scene(doc.dump(2), scene_file_); }

  // The InputError that parsing `text` throws.
  InputError error_of_text(const std::string& text) const {
    try {
      parse_scene(text, scene_file_);
    } catch (const InputError& e) {
      return e;
    }
    ADD_FAILURE() << "no InputError for:\n" << text;
    return InputError("", "", "");
  }
  InputError error_of(const json& doc) const { return error_of_text(doc.dump(2)); }

  fs::path dir_;
  fs::path scene_file_;
};

json full_scene() { return json::parse(kFullScene); }

// what() must name the file, then the JSON path, then say `message` (a regex).
#define EXPECT_SCENE_ERROR(error, path, message)                                               \
  do {                                                                                         \
    const InputError& e_ = (error);                                                            \
    EXPECT_EQ(e_.file(), scene_file_.string());                                                \
    EXPECT_EQ(e_.field(), (path));                                                             \
    EXPECT_TRUE(std::regex_search(                                                             \
        std::string(e_.what()),                                                                \
        std::regex(std::string("scene_under_test\\.json: ") + (path) + ": " + (message))))    \
        << e_.what();                                                                          \
  } while (false)

// ---------------------------------------------------------------------------------------------
// Valid scenes

TEST_F(SceneTest, FullSceneParsesIntoTheExpectedValues) {
  write_text(scene_file_, kFullScene);
  const Scene s = load_scene(scene_file_);
  EXPECT_EQ(s.file, scene_file_);
  EXPECT_EQ(s.name, "test scene");

  // Robot: the public UR10e DH table (Universal Robots), base and home from the file.
  EXPECT_EQ(s.robot.preset, "ur10e");
  const double d[6] = {0.1807, 0, 0, 0.17415, 0.11985, 0.11655};
  const double a[6] = {0, -0.6127, -0.57155, 0, 0, 0};
  const double alpha[6] = {M_PI / 2, 0, 0, M_PI / 2, -M_PI / 2, 0};
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(s.robot.dh[i].d_m, d[i], kTol) << i;
    EXPECT_NEAR(s.robot.dh[i].a_m, a[i], kTol) << i;
    EXPECT_NEAR(s.robot.dh[i].alpha_rad, alpha[i], kTol) << i;
    EXPECT_NEAR(s.robot.dh[i].theta_offset_rad, 0.0, kTol) << i;
    EXPECT_GT(s.robot.link_radii_m[i], 0.0) << i;
    EXPECT_LT(s.robot.joint_limits[i].lo_rad, s.robot.joint_limits[i].hi_rad) << i;
  }
  const double home_deg[6] = {10, -90, 45, -30, 90, 180};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(s.robot.home_rad[i], home_deg[i] * M_PI / 180, kTol) << i;
  EXPECT_NEAR(s.robot.joint_noise_rad, 0.1 * M_PI / 180, kTol);
  // Yaw 90 deg: the base's x axis is the world's y axis.
  EXPECT_TRUE(s.robot.X_WB.translation().isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE((s.robot.X_WB.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE((s.robot.X_WB.linear() * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitZ(), 1e-12));

  // Scanner, in radians.
  EXPECT_EQ(s.scanner.width, 320);
  EXPECT_EQ(s.scanner.height, 240);
  EXPECT_NEAR(s.scanner.fov_rad, M_PI / 3, kTol);
  EXPECT_DOUBLE_EQ(s.scanner.min_range_m, 0.1);
  EXPECT_DOUBLE_EQ(s.scanner.max_range_m, 2.5);
  EXPECT_DOUBLE_EQ(s.scanner.noise_sigma_m, 0.002);
  EXPECT_NEAR(s.scanner.breakdown_angle_rad, 80 * M_PI / 180, kTol);
  EXPECT_TRUE(s.scanner.X_FS.translation().isApprox(Eigen::Vector3d(0, 0, 0.05)));
  // Yaw 180 deg: x -> -x, y -> -y.
  EXPECT_TRUE((s.scanner.X_FS.linear() * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitX(), 1e-12));

  EXPECT_TRUE(s.workspace.box.min.isApprox(Eigen::Vector3d(-1, -1.5, -0.1)));
  EXPECT_TRUE(s.workspace.box.max.isApprox(Eigen::Vector3d(2, 1.5, 2)));
  EXPECT_DOUBLE_EQ(s.workspace.resolution_m, 0.05);
  EXPECT_TRUE(s.object_bbox.min.isApprox(Eigen::Vector3d(0.4, -0.3, 0.0)));
  EXPECT_TRUE(s.object_bbox.max.isApprox(Eigen::Vector3d(1.0, 0.3, 0.8)));

  ASSERT_EQ(s.objects.size(), 4u);
  const Shape& box = s.objects[0];
  EXPECT_EQ(box.kind, Shape::Kind::kBox);
  EXPECT_EQ(box.json_path, "/objects/0");
  EXPECT_TRUE(box.box_size_m.isApprox(Eigen::Vector3d(0.1, 0.2, 0.3)));
  EXPECT_TRUE(box.X_WO.translation().isApprox(Eigen::Vector3d(0.7, 0.0, 0.15)));
  // rpy (90, 0, 90): R = Rz(90) Rx(90). Rx(90) takes y to z, Rz(90) keeps z: y -> z.
  // x stays under Rx, Rz(90) takes it to y: x -> y.
  EXPECT_TRUE((box.X_WO.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE((box.X_WO.linear() * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d::UnitZ(), 1e-12));

  const Shape& cylinder = s.objects[1];
  EXPECT_EQ(cylinder.kind, Shape::Kind::kCylinder);
  EXPECT_EQ(cylinder.json_path, "/objects/1");
  EXPECT_DOUBLE_EQ(cylinder.radius_m, 0.05);
  EXPECT_DOUBLE_EQ(cylinder.height_m, 0.4);
  EXPECT_TRUE(cylinder.X_WO.isApprox(Pose::Identity()));  // no pose: identity

  const Shape& sphere = s.objects[2];
  EXPECT_EQ(sphere.kind, Shape::Kind::kSphere);
  EXPECT_DOUBLE_EQ(sphere.radius_m, 0.07);
  EXPECT_TRUE(sphere.X_WO.linear().isApprox(Eigen::Matrix3d::Identity()));  // no rpy_deg
  EXPECT_TRUE(sphere.X_WO.translation().isApprox(Eigen::Vector3d(0.6, 0.1, 0.5)));

  const Shape& mesh = s.objects[3];
  EXPECT_EQ(mesh.kind, Shape::Kind::kMesh);
  EXPECT_EQ(mesh.json_path, "/objects/3");
  EXPECT_TRUE(fs::equivalent(mesh.mesh_file, dir_ / "meshes" / "tet.off"));
  EXPECT_TRUE(mesh.mesh_file.is_absolute());
  EXPECT_DOUBLE_EQ(mesh.mesh_scale, 0.5);
  EXPECT_TRUE(mesh.X_WO.translation().isZero());  // no xyz
  const double c = std::sqrt(0.5);
  EXPECT_TRUE((mesh.X_WO.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d(c, c, 0), 1e-12));

  ASSERT_EQ(s.obstacles.size(), 1u);
  EXPECT_EQ(s.obstacles[0].kind, Shape::Kind::kBox);
  EXPECT_EQ(s.obstacles[0].json_path, "/obstacles/0");
}

TEST_F(SceneTest, ExplicitDhTableInDegreesWithZeroHome) {
  json doc = full_scene();
  doc["robot"] = json::parse(R"({
    "dh": [[0, 0.1, 90, 0], [-0.4, 0, 0, -90], [-0.3, 0, 0, 0],
           [0, 0.1, 90, 0], [0, 0.1, -90, 180], [0, 0.08, 0, 0]],
    "joint_limits_deg": [[-360, 360], [-180, 0], [-170, 170], [-360, 360], [-360, 360], [-360, 360]],
    "link_radii_m": [0.06, 0.05, 0.04, 0.04, 0.04, 0.03]
  })");
  const Scene s = parse(doc);
  EXPECT_EQ(s.robot.preset, "");
  EXPECT_NEAR(s.robot.dh[0].d_m, 0.1, kTol);
  EXPECT_NEAR(s.robot.dh[0].alpha_rad, M_PI / 2, kTol);
  EXPECT_NEAR(s.robot.dh[1].a_m, -0.4, kTol);
  EXPECT_NEAR(s.robot.dh[1].theta_offset_rad, -M_PI / 2, kTol);
  EXPECT_NEAR(s.robot.dh[4].alpha_rad, -M_PI / 2, kTol);
  EXPECT_NEAR(s.robot.dh[4].theta_offset_rad, M_PI, kTol);
  EXPECT_NEAR(s.robot.joint_limits[1].lo_rad, -M_PI, kTol);
  EXPECT_NEAR(s.robot.joint_limits[1].hi_rad, 0.0, kTol);
  EXPECT_NEAR(s.robot.joint_limits[2].hi_rad, 170 * M_PI / 180, kTol);
  EXPECT_DOUBLE_EQ(s.robot.link_radii_m[5], 0.03);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(s.robot.home_rad[i], 0.0) << i;
  EXPECT_TRUE(s.robot.X_WB.isApprox(Pose::Identity()));
  EXPECT_NEAR(s.robot.joint_noise_rad, 0.05 * M_PI / 180, kTol);  // the contract's default
}

TEST_F(SceneTest, PresetHomeIsUsedWithoutHomeDeg) {
  json doc = full_scene();
  doc["robot"].erase("home_deg");
  RobotConfig preset;
  ASSERT_TRUE(robot_preset("ur10e", &preset));
  const Scene s = parse(doc);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(s.robot.home_rad[i], preset.home_rad[i]) << i;
}

// The UR10e datasheet's speeds come with the preset; a scene may give its own limits, speed
// scale and scan time.
TEST_F(SceneTest, RateLimitsSpeedScaleAndScanTime) {
  json doc = full_scene();
  const Scene preset = parse(doc);
  const double deg = M_PI / 180;
  EXPECT_NEAR(preset.robot.rate_limits.velocity_rad_s[0], 120 * deg, 1e-12);
  EXPECT_NEAR(preset.robot.rate_limits.velocity_rad_s[1], 120 * deg, 1e-12);
  for (int j = 2; j < 6; ++j) EXPECT_NEAR(preset.robot.rate_limits.velocity_rad_s[j], 180 * deg, 1e-12);
  for (int j = 0; j < 6; ++j) EXPECT_EQ(preset.robot.rate_limits.acceleration_rad_s2[j], 5.0);
  EXPECT_EQ(preset.robot.speed_scale, 0.5);
  EXPECT_EQ(preset.scanner.scan_time_s, 1.0);

  doc["robot"]["joint_speed_limits_deg_s"] = {10, 20, 30, 40, 50, 60};
  doc["robot"]["joint_acceleration_limits_deg_s2"] = {90, 90, 90, 90, 90, 180};
  doc["robot"]["speed_scale"] = 1.0;
  doc["scanner"]["scan_time_s"] = 25;
  const Scene s = parse(doc);
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(s.robot.rate_limits.velocity_rad_s[j], 10 * (j + 1) * deg, 1e-12);
  EXPECT_NEAR(s.robot.rate_limits.acceleration_rad_s2[5], M_PI, 1e-12);
  EXPECT_EQ(s.robot.speed_scale, 1.0);
  EXPECT_EQ(s.scanner.scan_time_s, 25.0);

  json zero = full_scene();
  zero["robot"]["speed_scale"] = 0;
  EXPECT_SCENE_ERROR(error_of(zero), "/robot/speed_scale", "must be greater than 0");
  json fast = full_scene();
  fast["robot"]["speed_scale"] = 1.5;
  EXPECT_SCENE_ERROR(error_of(fast), "/robot/speed_scale", "must be at most 1");
  json stuck = full_scene();
  stuck["robot"]["joint_speed_limits_deg_s"] = {10, 20, 0, 40, 50, 60};
  EXPECT_SCENE_ERROR(error_of(stuck), "/robot/joint_speed_limits_deg_s/2", "must be greater than 0");
  json negative = full_scene();
  negative["scanner"]["scan_time_s"] = -1;
  EXPECT_SCENE_ERROR(error_of(negative), "/scanner/scan_time_s", "must be at least 0");
}

TEST_F(SceneTest, ObjectsMayBeEmptyAndScannerAndObstaclesOmitted) {
  json doc = full_scene();
  doc["objects"] = json::array();
  doc.erase("obstacles");
  doc.erase("scanner");
  doc["workspace"].erase("resolution_m");
  const Scene s = parse(doc);
  EXPECT_TRUE(s.objects.empty());
  EXPECT_TRUE(s.obstacles.empty());
  // Contract §2's defaults.
  EXPECT_EQ(s.scanner.width, 256);
  EXPECT_EQ(s.scanner.height, 256);
  EXPECT_NEAR(s.scanner.fov_rad, 45 * M_PI / 180, kTol);
  EXPECT_DOUBLE_EQ(s.scanner.min_range_m, 0.05);
  EXPECT_DOUBLE_EQ(s.scanner.max_range_m, 3.0);
  EXPECT_DOUBLE_EQ(s.scanner.noise_sigma_m, 0.001);
  EXPECT_NEAR(s.scanner.breakdown_angle_rad, 70 * M_PI / 180, kTol);
  EXPECT_TRUE(s.scanner.X_FS.isApprox(Pose::Identity()));
  EXPECT_DOUBLE_EQ(s.workspace.resolution_m, 0.02);
}

TEST_F(SceneTest, AbsoluteMeshPathsAreKept) {
  json doc = full_scene();
  doc["objects"][3]["mesh"]["file"] = (dir_ / "meshes" / "tet.off").string();
  const Scene s = parse_scene(doc.dump(), "elsewhere/scene.json");
  EXPECT_TRUE(fs::equivalent(s.objects[3].mesh_file, dir_ / "meshes" / "tet.off"));
}

TEST(ShippedScenes, EveryDatasetSceneLoads) {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(INSITU_DATASETS_DIR) / "scenes")) {
    if (entry.path().extension() != ".json") continue;
    ++count;
    EXPECT_NO_THROW({
      const Scene s = load_scene(entry.path());
      for (const Shape& shape : s.objects) {
        if (shape.kind == Shape::Kind::kMesh) {
          EXPECT_TRUE(fs::is_regular_file(shape.mesh_file));
        }
      }
    }) << entry.path();
  }
  EXPECT_GT(count, 0);
}

// ---------------------------------------------------------------------------------------------
// Defaults: the structs, the schema's "default" values and contract §2 must all agree.

TEST(SceneDefaults, StructDefaultsEqualTheSchemaDefaults) {
  const json schema = json::parse(embedded::kSchema_scene);
  const json& scanner = schema.at("properties").at("scanner").at("properties");
  const ScannerConfig d;

  // Every scanner key is checked here: a new key without a test entry fails.
  std::set<std::string> checked;
  auto default_of = [&](const char* key) {
    checked.insert(key);
    return scanner.at(key).at("default");
  };
  EXPECT_EQ(default_of("width").get<int>(), 256);  // contract §2
  EXPECT_EQ(d.width, scanner.at("width").at("default").get<int>());
  EXPECT_EQ(default_of("height").get<int>(), 256);
  EXPECT_EQ(d.height, scanner.at("height").at("default").get<int>());
  EXPECT_EQ(default_of("fov_deg").get<double>(), 45.0);
  EXPECT_NEAR(d.fov_rad, scanner.at("fov_deg").at("default").get<double>() * M_PI / 180, kTol);
  EXPECT_EQ(default_of("min_range_m").get<double>(), 0.05);
  EXPECT_EQ(d.min_range_m, scanner.at("min_range_m").at("default").get<double>());
  EXPECT_EQ(default_of("max_range_m").get<double>(), 3.0);
  EXPECT_EQ(d.max_range_m, scanner.at("max_range_m").at("default").get<double>());
  EXPECT_EQ(default_of("noise_sigma_m").get<double>(), 0.001);
  EXPECT_EQ(d.noise_sigma_m, scanner.at("noise_sigma_m").at("default").get<double>());
  EXPECT_EQ(default_of("breakdown_angle_deg").get<double>(), 70.0);
  EXPECT_NEAR(d.breakdown_angle_rad,
              scanner.at("breakdown_angle_deg").at("default").get<double>() * M_PI / 180, kTol);
  EXPECT_EQ(default_of("scan_time_s").get<double>(), 1.0);
  EXPECT_EQ(d.scan_time_s, scanner.at("scan_time_s").at("default").get<double>());
  // mount: a POSE whose default is {} with zero xyz and rpy_deg, i.e. the identity.
  checked.insert("mount");
  EXPECT_EQ(scanner.at("mount").at("$ref"), "#/$defs/pose");
  const json& pose = schema.at("$defs").at("pose");
  EXPECT_EQ(pose.at("default"), json::object());
  EXPECT_EQ(pose.at("properties").at("xyz").at("default"), json::parse("[0, 0, 0]"));
  EXPECT_EQ(pose.at("properties").at("rpy_deg").at("default"), json::parse("[0, 0, 0]"));
  EXPECT_TRUE(d.X_FS.isApprox(Pose::Identity()));
  for (const auto& item : scanner.items()) EXPECT_TRUE(checked.count(item.key())) << item.key();

  const json& workspace = schema.at("properties").at("workspace").at("properties");
  EXPECT_EQ(workspace.at("resolution_m").at("default").get<double>(), 0.02);
  EXPECT_EQ(WorkspaceConfig{}.resolution_m, workspace.at("resolution_m").at("default").get<double>());

  const json& robot = schema.at("properties").at("robot").at("properties");
  EXPECT_EQ(robot.at("joint_noise_deg").at("default").get<double>(), 0.05);
  EXPECT_NEAR(RobotConfig{}.joint_noise_rad,
              robot.at("joint_noise_deg").at("default").get<double>() * M_PI / 180, kTol);
  EXPECT_TRUE(RobotConfig{}.X_WB.isApprox(Pose::Identity()));
  EXPECT_EQ(robot.at("speed_scale").at("default").get<double>(), 0.5);
  EXPECT_EQ(RobotConfig{}.speed_scale, robot.at("speed_scale").at("default").get<double>());

  const json& mesh = schema.at("$defs").at("shape").at("properties").at("mesh").at("properties");
  EXPECT_EQ(Shape{}.mesh_scale, mesh.at("scale").at("default").get<double>());
}

// ---------------------------------------------------------------------------------------------
// Errors: file name and JSON path in every message.

TEST_F(SceneTest, MisspeltKeyAtTopLevel) {
  json doc = full_scene();
  doc["obstacels"] = doc["obstacles"];
  doc.erase("obstacles");
  EXPECT_SCENE_ERROR(error_of(doc), "/obstacels",
                     "unknown key \"obstacels\" \\(did you mean \"obstacles\"\\?\\)");
}

TEST_F(SceneTest, MisspeltKeyInRobot) {
  json doc = full_scene();
  doc["robot"]["presett"] = doc["robot"]["preset"];
  doc["robot"].erase("preset");
  EXPECT_SCENE_ERROR(error_of(doc), "/robot/presett", "unknown key \"presett\" \\(did you mean \"preset\"");
}

TEST_F(SceneTest, MisspeltKeyInScanner) {
  json doc = full_scene();
  doc["scanner"]["fov"] = 45;
  EXPECT_SCENE_ERROR(error_of(doc), "/scanner/fov", "unknown key \"fov\"");
}

TEST_F(SceneTest, MisspeltKeyInScannerMount) {
  json doc = full_scene();
  doc["scanner"]["mount"]["rpy"] = {0, 0, 0};
  EXPECT_SCENE_ERROR(error_of(doc), "/scanner/mount/rpy", "unknown key \"rpy\"");
}

TEST_F(SceneTest, MisspeltKeyInsideAShape) {
  json doc = full_scene();
  doc["objects"][0]["box"] = {{"sise", {1, 1, 1}}};
  EXPECT_SCENE_ERROR(error_of(doc), "/objects/0/box/sise", "unknown key \"sise\" \\(did you mean \"size\"");

  json pose = full_scene();
  pose["obstacles"][0]["pos"] = pose["obstacles"][0]["pose"];
  pose["obstacles"][0].erase("pose");
  EXPECT_SCENE_ERROR(error_of(pose), "/obstacles/0/pos", "unknown key \"pos\" \\(did you mean \"pose\"");

  json kind = full_scene();
  kind["objects"][1]["cilinder"] = kind["objects"][1]["cylinder"];
  kind["objects"][1].erase("cylinder");
  EXPECT_SCENE_ERROR(error_of(kind), "/objects/1/cilinder", "unknown key \"cilinder\"");
}

TEST_F(SceneTest, WrongType) {
  json doc = full_scene();
  doc["scanner"]["fov_deg"] = "45";
  EXPECT_SCENE_ERROR(error_of(doc), "/scanner/fov_deg", "expected number, got string \"45\"");

  json width = full_scene();
  width["scanner"]["width"] = 320.5;
  EXPECT_SCENE_ERROR(error_of(width), "/scanner/width", "expected integer, got number 320.5");

  json objects = full_scene();
  objects["objects"] = json::object();
  EXPECT_SCENE_ERROR(error_of(objects), "/objects", "expected array, got object");
}

TEST_F(SceneTest, MissingRequiredKey) {
  for (const char* key : {"name", "robot", "workspace", "object_bbox", "objects"}) {
    json doc = full_scene();
    doc.erase(key);
    EXPECT_SCENE_ERROR(error_of(doc), std::string("/") + key,
                       std::string("missing required key \"") + key + "\"");
  }
  json doc = full_scene();
  doc["objects"][2]["sphere"].erase("radius");
  EXPECT_SCENE_ERROR(error_of(doc), "/objects/2/sphere/radius", "missing required key \"radius\"");
}

TEST_F(SceneTest, MissingMeshFileNamesThePathItTried) {
  json doc = full_scene();
  doc["objects"][3]["mesh"]["file"] = "meshes/../nope/missing.ply";
  const std::string tried = (dir_ / "nope" / "missing.ply").string();
  const InputError e = error_of(doc);
  EXPECT_SCENE_ERROR(e, "/objects/3/mesh/file", "mesh file not found");
  EXPECT_NE(std::string(e.what()).find("\"" + tried + "\""), std::string::npos) << e.what();
}

TEST_F(SceneTest, UnsupportedMeshFormat) {
  json doc = full_scene();
  write_text(dir_ / "meshes" / "tet.xyz", "0 0 0\n");
  doc["objects"][3]["mesh"]["file"] = "meshes/tet.xyz";
  EXPECT_SCENE_ERROR(error_of(doc), "/objects/3/mesh/file", "unsupported mesh format \"\\.xyz\"");
}

TEST_F(SceneTest, MalformedMeshNamesTheSceneTheKeyAndTheFile) {
  json doc = full_scene();
  write_text(dir_ / "meshes" / "cut.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n");  // ends in the vertices
  doc["objects"][3]["mesh"]["file"] = "meshes/cut.off";
  const InputError e = error_of(doc);
  EXPECT_SCENE_ERROR(e, "/objects/3/mesh/file", "cannot read \".*cut\\.off\": assimp: ");
  write_text(dir_ / "meshes" / "lines.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n");  // no triangle
  doc["objects"][3]["mesh"]["file"] = "meshes/lines.obj";
  EXPECT_SCENE_ERROR(error_of(doc), "/objects/3/mesh/file", "cannot read \".*lines\\.obj\": ");
}

TEST_F(SceneTest, MeshShapesHoldTheirScaledTriangles) {
  // The tetrahedron of kTetrahedronOff at scale 0.5, its faces as in the file.
  const Scene scene = parse(full_scene());
  const Shape& mesh = scene.objects[3];
  ASSERT_NE(mesh.mesh, nullptr);
  EXPECT_EQ(&mesh.mesh_triangles(), mesh.mesh.get());
  Eigen::Matrix3Xf vertices(3, 4);
  vertices << 0, 0.5, 0, 0,
              0, 0, 0.5, 0,
              0, 0, 0, 0.5;
  Eigen::Matrix3Xi triangles(3, 4);
  triangles << 0, 0, 0, 1,
               2, 1, 3, 2,
               1, 3, 2, 3;
  EXPECT_EQ(mesh.mesh->vertices, vertices);
  EXPECT_EQ(mesh.mesh->triangles, triangles);
}

TEST_F(SceneTest, ObjectBoxOutsideTheWorkspace) {
  json doc = full_scene();
  doc["object_bbox"]["max"] = {1.0, 0.3, 2.5};  // the workspace ends at z = 2
  EXPECT_SCENE_ERROR(error_of(doc), "/object_bbox", "lies outside the workspace");
}

TEST_F(SceneTest, MinGreaterThanMax) {
  json doc = full_scene();
  doc["workspace"]["min"] = {-1, 2, -0.1};  // y: 2 > 1.5
  EXPECT_SCENE_ERROR(error_of(doc), "/workspace", "min must be less than max");

  json bbox = full_scene();
  bbox["object_bbox"]["min"] = {0.4, -0.3, 0.8};  // z: min == max
  EXPECT_SCENE_ERROR(error_of(bbox), "/object_bbox", "min must be less than max");
}

TEST_F(SceneTest, RangesOutOfOrder) {
  json doc = full_scene();
  doc["scanner"]["min_range_m"] = 2.5;  // == max_range_m
  EXPECT_SCENE_ERROR(error_of(doc), "/scanner/min_range_m", "must be less than max_range_m \\(2\\.5 m\\)");

  json defaults = full_scene();
  defaults["scanner"] = {{"max_range_m", 0.04}};  // below the default min_range_m 0.05
  EXPECT_SCENE_ERROR(error_of(defaults), "/scanner/max_range_m",
                     "must be greater than min_range_m \\(0\\.05 m\\)");
}

TEST_F(SceneTest, ValuesOutOfRange) {
  json fov = full_scene();
  fov["scanner"]["fov_deg"] = 180;
  EXPECT_SCENE_ERROR(error_of(fov), "/scanner/fov_deg", "must be less than 180, got 180");
  json width = full_scene();
  width["scanner"]["width"] = 0;
  EXPECT_SCENE_ERROR(error_of(width), "/scanner/width", "must be at least 1, got 0");
  json range = full_scene();
  range["scanner"]["min_range_m"] = 0;
  EXPECT_SCENE_ERROR(error_of(range), "/scanner/min_range_m", "must be greater than 0");
  json radius = full_scene();
  radius["objects"][2]["sphere"]["radius"] = -0.1;
  EXPECT_SCENE_ERROR(error_of(radius), "/objects/2/sphere/radius", "must be greater than 0");
  json size = full_scene();
  size["objects"][0]["box"]["size"][1] = 0;
  EXPECT_SCENE_ERROR(error_of(size), "/objects/0/box/size/1", "must be greater than 0");
  json xyz = full_scene();
  xyz["robot"]["base"]["xyz"] = {1, 2};
  EXPECT_SCENE_ERROR(error_of(xyz), "/robot/base/xyz", "expected exactly 3 items, got 2");
}

TEST_F(SceneTest, BadPresetName) {
  json doc = full_scene();
  doc["robot"]["preset"] = "ur5";
  EXPECT_SCENE_ERROR(error_of(doc), "/robot/preset", "expected one of \"ur5e\", \"ur10e\", got \"ur5\"");
}

TEST_F(SceneTest, SyntaxErrorGivesTheLine) {
  // A missing comma after line 3's value: the parser stops at the end of the unexpected token,
  // line 4's key "workspace" (columns 3 to 13).
  const std::string text =
      "{\n"
      "  \"name\": \"x\",\n"
      "  \"robot\": {\"preset\": \"ur5e\"}\n"
      "  \"workspace\": {}\n"
      "}\n";
  const InputError e = error_of_text(text);
  EXPECT_EQ(e.file(), scene_file_.string());
  EXPECT_TRUE(std::regex_search(std::string(e.what()),
                                std::regex("scene_under_test\\.json: line 4, column 13: syntax error")))
      << e.what();
}

TEST_F(SceneTest, DuplicateKey) {
  const std::string text = R"({"name": "x", "name": "y"})";
  EXPECT_SCENE_ERROR(error_of_text(text), "/name", "duplicate key \"name\"");
}

TEST_F(SceneTest, BothPresetAndDh) {
  json doc = full_scene();
  doc["robot"]["dh"] = json::array();
  for (int i = 0; i < 6; ++i) doc["robot"]["dh"].push_back({0, 0.1, 0, 0});
  doc["robot"]["joint_limits_deg"] = json::array();
  for (int i = 0; i < 6; ++i) doc["robot"]["joint_limits_deg"].push_back({-360, 360});
  doc["robot"]["link_radii_m"] = {0.05, 0.05, 0.05, 0.05, 0.05, 0.05};
  EXPECT_SCENE_ERROR(error_of(doc), "/robot", "give exactly one of \"preset\" or \"dh\"");
}

TEST_F(SceneTest, NeitherPresetNorDh) {
  json doc = full_scene();
  doc["robot"].erase("preset");
  EXPECT_SCENE_ERROR(error_of(doc), "/robot", "give exactly one of \"preset\" or \"dh\"");
}

TEST_F(SceneTest, DhWithWrongRowCount) {
  json doc = full_scene();
  doc["robot"] = {{"dh", json::array()}, {"joint_limits_deg", json::array()}, {"link_radii_m", json::array()}};
  for (int i = 0; i < 5; ++i) doc["robot"]["dh"].push_back({0, 0.1, 0, 0});
  for (int i = 0; i < 6; ++i) doc["robot"]["joint_limits_deg"].push_back({-360, 360});
  doc["robot"]["link_radii_m"] = {0.05, 0.05, 0.05, 0.05, 0.05, 0.05};
  EXPECT_SCENE_ERROR(error_of(doc), "/robot/dh", "expected exactly 6 items, got 5");

  doc["robot"]["dh"].push_back({0, 0.1, 0});  // sixth row with 3 numbers
  EXPECT_SCENE_ERROR(error_of(doc), "/robot/dh/5", "expected exactly 4 items, got 3");
}

TEST_F(SceneTest, DhNeedsLimitsAndRadii) {
  json doc = full_scene();
  doc["robot"] = {{"dh", json::array()}, {"link_radii_m", {0.05, 0.05, 0.05, 0.05, 0.05, 0.05}}};
  for (int i = 0; i < 6; ++i) doc["robot"]["dh"].push_back({0, 0.1, 0, 0});
  EXPECT_SCENE_ERROR(error_of(doc), "/robot", "\"dh\" requires \"joint_limits_deg\", which is missing");
}

TEST_F(SceneTest, DhJointLimitsLoBelowHi) {
  json doc = full_scene();
  doc["robot"] = {{"dh", json::array()}, {"joint_limits_deg", json::array()},
                  {"link_radii_m", {0.05, 0.05, 0.05, 0.05, 0.05, 0.05}}};
  for (int i = 0; i < 6; ++i) doc["robot"]["dh"].push_back({0, 0.1, 0, 0});
  for (int i = 0; i < 6; ++i) doc["robot"]["joint_limits_deg"].push_back({-360, 360});
  doc["robot"]["joint_limits_deg"][2] = {90, -90};
  EXPECT_SCENE_ERROR(error_of(doc), "/robot/joint_limits_deg/2", "lo must be less than hi, got \\[90, -90\\]");

  // A home of zeros outside the limits, with no home_deg to replace it.
  doc["robot"]["joint_limits_deg"][2] = {10, 90};
  EXPECT_SCENE_ERROR(error_of(doc), "/robot", "no \"home_deg\" given.*outside joint 3's limits");
}

TEST_F(SceneTest, HomeOutsideTheJointLimits) {
  json doc = full_scene();
  doc["robot"]["home_deg"][2] = 200;  // the UR elbow is limited to +-180 deg
  EXPECT_SCENE_ERROR(error_of(doc), "/robot/home_deg/2", "200 deg is outside joint 3's limits");
}

TEST_F(SceneTest, TwoShapeKindsInOneShape) {
  json doc = full_scene();
  doc["objects"][0]["sphere"] = {{"radius", 0.1}};
  EXPECT_SCENE_ERROR(error_of(doc), "/objects/0", "a shape needs exactly one of \"box\"");
  json none = full_scene();
  none["objects"][2].erase("sphere");
  EXPECT_SCENE_ERROR(error_of(none), "/objects/2", "a shape needs exactly one of \"box\"");
}

TEST_F(SceneTest, MissingSceneFile) {
  const fs::path missing = dir_ / "no_such_scene.json";
  try {
    load_scene(missing);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), missing.string());
    EXPECT_TRUE(std::regex_search(std::string(e.what()), std::regex("no_such_scene\\.json: cannot open")))
        << e.what();
  }
}

}  // namespace
}  // namespace insitu
