#include "schemas/pose_json.h"

#include <array>
#include <cmath>
#include <initializer_list>
#include <string_view>

#include <nlohmann/json.hpp>

#include "schemas/error.h"

namespace insitu {
namespace {

std::string child_path(const std::string& json_path, std::string_view key) {
  std::string escaped;  // RFC 6901: '~' -> "~0", '/' -> "~1"
  for (char c : key) {
    if (c == '~') escaped += "~0";
    else if (c == '/') escaped += "~1";
    else escaped += c;
  }
  return json_path + "/" + escaped;
}

void require_object_with_keys(const nlohmann::json& j, const std::string& file,
                              const std::string& json_path,
                              std::initializer_list<std::string_view> allowed) {
  if (!j.is_object()) throw InputError(file, json_path, "expected an object");
  for (const auto& item : j.items()) {
    bool known = false;
    for (std::string_view key : allowed) known = known || item.key() == key;
    if (!known) throw InputError(file, child_path(json_path, item.key()), "unknown key");
  }
}

template <std::size_t N>
std::array<double, N> numbers_from_json(const nlohmann::json& j, const std::string& file,
                                        const std::string& json_path) {
  if (!j.is_array() || j.size() != N) {
    throw InputError(file, json_path, "expected an array of " + std::to_string(N) + " numbers");
  }
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    out[i] = finite_number_from_json(j[i], file, json_path + "/" + std::to_string(i));
  }
  return out;
}

}  // namespace

double finite_number_from_json(const nlohmann::json& j, const std::string& file,
                               const std::string& json_path) {
  if (!j.is_number()) throw InputError(file, json_path, "expected a number");
  const double value = j.get<double>();
  if (!std::isfinite(value)) throw InputError(file, json_path, "number is not finite");
  return value;
}

Eigen::Vector3d vector3_from_json(const nlohmann::json& j, const std::string& file,
                                  const std::string& json_path) {
  const auto a = numbers_from_json<3>(j, file, json_path);
  return {a[0], a[1], a[2]};
}

nlohmann::json vector3_to_json(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

Pose pose_from_json_rpy_deg(const nlohmann::json& j, const std::string& file,
                            const std::string& json_path) {
  require_object_with_keys(j, file, json_path, {"xyz", "rpy_deg"});
  Eigen::Vector3d xyz_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy_deg = Eigen::Vector3d::Zero();
  if (j.contains("xyz")) xyz_m = vector3_from_json(j["xyz"], file, json_path + "/xyz");
  if (j.contains("rpy_deg")) rpy_deg = vector3_from_json(j["rpy_deg"], file, json_path + "/rpy_deg");
  return pose_from_xyz_rpy_deg(xyz_m, rpy_deg);
}

nlohmann::json pose_to_json_rpy_deg(const Pose& X) {
  const Eigen::Vector3d rpy_rad = rpy_rad_from_rotation(X.linear());
  return {{"xyz", vector3_to_json(X.translation())},
          {"rpy_deg", vector3_to_json(rpy_rad.unaryExpr([](double a) { return rad_to_deg(a); }))}};
}

Pose pose_from_json_quat_wxyz(const nlohmann::json& j, const std::string& file,
                              const std::string& json_path) {
  require_object_with_keys(j, file, json_path, {"xyz", "quat_wxyz"});
  for (const char* key : {"xyz", "quat_wxyz"}) {
    if (!j.contains(key)) throw InputError(file, json_path, std::string("missing key \"") + key + "\"");
  }
  const Eigen::Vector3d xyz_m = vector3_from_json(j["xyz"], file, json_path + "/xyz");
  const auto wxyz = numbers_from_json<4>(j["quat_wxyz"], file, json_path + "/quat_wxyz");
  const double norm = std::sqrt(wxyz[0] * wxyz[0] + wxyz[1] * wxyz[1] + wxyz[2] * wxyz[2] + wxyz[3] * wxyz[3]);
  if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance)) {
    throw InputError(file, json_path + "/quat_wxyz",
                     "quaternion norm is " + std::to_string(norm) + ", expected 1");
  }
  return pose_from_xyz_quat_wxyz(xyz_m, wxyz);
}

nlohmann::json pose_to_json_quat_wxyz(const Pose& X) {
  const std::array<double, 4> q = quat_wxyz(X);
  return {{"xyz", vector3_to_json(X.translation())},
          {"quat_wxyz", nlohmann::json::array({q[0], q[1], q[2], q[3]})}};
}

Eigen::Vector3d rpy_rad_from_rotation(const Eigen::Matrix3d& R) {
  // R = Rz(yaw) Ry(pitch) Rx(roll). Yaw from the first column (its xy part is cos(pitch) times
  // (cos yaw, sin yaw)); then M = Rz(-yaw) R = Ry(pitch) Rx(roll) has rows
  // (cp, sp sr, sp cr), (0, cr, -sr), (-sp, cp sr, cp cr), from which roll and pitch follow
  // with well-conditioned atan2s whatever yaw was, so R is reproduced to rounding even near
  // gimbal lock. At the lock itself the first column has no xy part (to rounding): roll = 0,
  // pitch = +-pi/2 and R = Rz(yaw) Ry(+-pi/2), whose second column is (-sin yaw, cos yaw, 0).
  constexpr double kLockTolerance = 1e-15;  // below it, forcing roll = 0 moves R by < 1e-15
  if (std::hypot(R(0, 0), R(1, 0)) <= kLockTolerance) {
    return {0.0, std::copysign(kPi / 2, -R(2, 0)), std::atan2(-R(0, 1), R(1, 1))};
  }
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  const Eigen::Matrix3d M = Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R;
  const double roll = std::atan2(-M(1, 2), M(1, 1));
  const double pitch = std::atan2(-M(2, 0), M(0, 0));
  return {roll, pitch, yaw};
}

Aabb aabb_from_json(const nlohmann::json& j, const std::string& file, const std::string& json_path) {
  require_object_with_keys(j, file, json_path, {"min", "max"});
  for (const char* key : {"min", "max"}) {
    if (!j.contains(key)) throw InputError(file, json_path, std::string("missing key \"") + key + "\"");
  }
  Aabb box;
  box.min = vector3_from_json(j["min"], file, json_path + "/min");
  box.max = vector3_from_json(j["max"], file, json_path + "/max");
  if (!(box.min.array() < box.max.array()).all()) {
    throw InputError(file, json_path, "min must be less than max on every axis");
  }
  return box;
}

nlohmann::json aabb_to_json(const Aabb& box) {
  return {{"min", vector3_to_json(box.min)}, {"max", vector3_to_json(box.max)}};
}

}  // namespace insitu
