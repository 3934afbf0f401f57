#include "pipeline/sim_driver.h"

#include <stdlib.h>

#include <cstdio>
#include <exception>
#include <istream>
#include <ostream>
#include <string>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/external_executor.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/dataset.h"
#include "schemas/error.h"
#include "schemas/json_schema.h"
#include "schemas/pose_json.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

using nlohmann::json;

json joints_to_json(const JointVector& q_rad) {
  json out = json::array();
  for (double q : q_rad) out.push_back(rad_to_deg(q));
  return out;
}

json error_response(const std::string& error) { return {{"ok", false}, {"error", error}}; }

// The folder scans go to; one the driver created itself is removed when it returns.
class ScanFolder {
 public:
  explicit ScanFolder(const std::filesystem::path& requested) {
    if (!requested.empty()) {
      std::filesystem::create_directories(requested);
      path_ = std::filesystem::absolute(requested);
      return;
    }
    std::string pattern = (std::filesystem::temp_directory_path() / "insitu-sim-driver-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) {
      throw std::filesystem::filesystem_error("cannot create a temporary scan folder", pattern,
                                              std::error_code(errno, std::generic_category()));
    }
    path_ = pattern;
    owned_ = true;
  }
  ~ScanFolder() {
    std::error_code ignored;
    if (owned_) std::filesystem::remove_all(path_, ignored);
  }
  ScanFolder(const ScanFolder&) = delete;
  ScanFolder& operator=(const ScanFolder&) = delete;
  const std::filesystem::path& path() const { return path_; }
  /// Keeps a temporary folder after all: insitu may still be reading the last scan's PNG.
  void keep() { owned_ = false; }

 private:
  std::filesystem::path path_;
  bool owned_ = false;
};

class SimDriver {
 public:
  SimDriver(const Scene& scene, std::uint64_t seed, const std::filesystem::path& scan_dir)
      : executor_(scene, seed),
        folder_(scan_dir),
        relocates_(!scene.robot.stations.X_WB.empty()) {}

  void keep_scans() { folder_.keep(); }

  /// The response to one request line; `*bye` is set when it was bye.
  json answer(const std::string& line, bool* bye) {
    json request;
    try {
      request = parse_json_text(line, "request");
    } catch (const InputError& e) {
      return error_response(e.what());
    }
    const auto op = request.is_object() ? request.find("op") : request.end();
    if (!request.is_object() || op == request.end() || !op->is_string()) {
      return error_response("request: expected an object with a string \"op\"");
    }
    const std::string name = op->get<std::string>();
    if (name != "hello" && name != "move" && name != "scan" && name != "relocate" &&
        name != "bye") {
      return error_response("request: /op: unknown op \"" + name +
                            "\" (allowed: \"hello\", \"move\", \"scan\", \"relocate\", \"bye\")");
    }
    try {
      validate_protocol_message(request, name + "_request", "request");
    } catch (const InputError& e) {
      return error_response(e.what());
    }
    if (!said_hello_ && name != "hello" && name != "bye") {
      return error_response("request: the first request must be hello, got \"" + name + "\"");
    }
    try {
      if (name == "hello") return hello();
      if (name == "move") return move(request["path_deg"], request.value("times_s", json::array()));
      if (name == "scan") return scan(request["index"].get<int>());
      if (name == "relocate") return relocate(request["base"]);
    } catch (const std::exception& e) {
      return error_response(name + ": " + e.what());
    }
    *bye = true;
    return {{"ok", true}};
  }

 private:
  json hello() {
    said_hello_ = true;
    json out = {{"ok", true},
                {"protocol", kExecutorProtocolVersion},
                {"joint_deg", joints_to_json(executor_.reported_configuration())},
                {"timed_moves", true}};
    if (relocates_) out["relocates"] = true;
    return out;
  }

  json move(const json& path_deg, const json& times_s) {
    JointTrajectory trajectory;
    trajectory.waypoints_rad.resize(path_deg.size());
    for (std::size_t i = 0; i < path_deg.size(); ++i) {
      for (std::size_t j = 0; j < 6; ++j)
        trajectory.waypoints_rad[i][j] = deg_to_rad(path_deg[i][j].get<double>());
    }
    for (const json& t : times_s) trajectory.times_s.push_back(t.get<double>());
    const MotionResult result = executor_.move(trajectory);
    return {{"ok", true},
            {"reached", static_cast<bool>(result)},
            {"joint_deg", joints_to_json(result.reported_rad)},
            {"path_length_rad", result.path_length_rad},
            {"duration_s", result.duration_s},
            {"message", result.message}};
  }

  json scan(int index) {
    const Scan scan = executor_.scan(index);
    char name[32];
    std::snprintf(name, sizeof name, "%04d.png", index);
    const std::filesystem::path png = folder_.path() / name;
    const double range_scale_m = Dataset{}.range_scale_m;
    write_range_image(png, scan.image, range_scale_m);
    return {{"ok", true},
            {"png", png.string()},
            {"range_scale_m", range_scale_m},
            {"joint_deg", joints_to_json(scan.joint_rad)},
            {"scanner_pose", pose_to_json_quat_wxyz(scan.X_WS)},
            {"duration_s", scan.duration_s}};
  }

  // The cart is moved as SimExecutor::relocate() moves it. Its scans then report X_WS through
  // the base it reports (the base answered here), so scan() needs nothing more.
  json relocate(const json& base) {
    if (!relocates_) {
      // insitu never asks a driver whose hello did not offer it; another client has erred.
      return error_response("relocate: the scene has no robot.stations, so this driver's hello "
                            "did not say relocates");
    }
    Pose X_WB = Pose::Identity();
    try {
      X_WB = pose_from_json_quat_wxyz(base, "request", "/base");
    } catch (const InputError& e) {
      return error_response(e.what());  // "request: /base/quat_wxyz: ..."
    }
    const RelocationResult result = executor_.relocate(X_WB);
    // A cart not put there leaves the base where the simulator reported it before.
    const Pose& X_WB_reported = result.moved ? result.X_WB : executor_.reported_base();
    json out = {{"ok", true},
                {"moved", result.moved},
                {"base", pose_to_json_quat_wxyz(X_WB_reported)},
                {"joint_deg", joints_to_json(result.reported_rad)},
                {"duration_s", result.duration_s}};
    if (!result.message.empty()) out["message"] = result.message;
    return out;
  }

  SimExecutor executor_;
  ScanFolder folder_;
  bool relocates_ = false;  // the scene has robot.stations: hello says relocates
  bool said_hello_ = false;
};

}  // namespace

int run_sim_driver(const SimDriverOptions& options, std::istream& in, std::ostream& out) {
  const Scene scene = load_scene(options.scene_file);
  SimDriver driver(scene, options.seed, options.scan_dir);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    bool bye = false;
    const json response = driver.answer(line, &bye);
    // Non-ASCII in an error message (a quoted request) must not make dump() throw.
    out << response.dump(-1, ' ', false, json::error_handler_t::replace) << '\n' << std::flush;
    if (!out) return 1;
    if (bye) return 0;
  }
  // The input ended without bye (insitu died, or something between it and us): the last PNG
  // may not have been read yet, so the folder stays.
  driver.keep_scans();
  return 0;
}

}  // namespace insitu
