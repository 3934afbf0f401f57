#pragma once
/// @file
/// Poses, vectors and boxes to and from JSON, in both file forms of contract §2 and §5:
///   {"xyz": [x, y, z], "rpy_deg": [roll, pitch, yaw]}   (scene files, the scanner mount)
///   {"xyz": [x, y, z], "quat_wxyz": [w, x, y, z]}       (dataset scan poses, report.json)
/// Metres and degrees in the files, radians inside. The readers check everything themselves
/// (object, unknown keys, array lengths, finite numbers), so they are safe with or without a
/// JSON Schema pass before them. `json_path` is the JSON pointer of `j` in its document (e.g.
/// "/scanner/mount"); errors name the path of the offending element below it.

#include <string>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "schemas/pose.h"

namespace insitu {

/// A quaternion in a file may differ from unit norm by this much (rounded decimals); it is
/// normalised on reading.
constexpr double kQuaternionNormTolerance = 1e-3;

/// A finite number. @throws InputError(file, json_path, ...) if `j` is not a number or not finite.
double finite_number_from_json(const nlohmann::json& j, const std::string& file,
                               const std::string& json_path);

/// An array of exactly three finite numbers. @throws InputError naming the path (or element).
Eigen::Vector3d vector3_from_json(const nlohmann::json& j, const std::string& file,
                                  const std::string& json_path);
nlohmann::json vector3_to_json(const Eigen::Vector3d& v);

/// {"xyz": [m], "rpy_deg": [deg]}, both keys optional (zero), R = Rz(yaw) Ry(pitch) Rx(roll).
/// @throws InputError for a non-object, an unknown key, a wrong length or a non-finite number.
Pose pose_from_json_rpy_deg(const nlohmann::json& j, const std::string& file,
                            const std::string& json_path);

/// Writes {"xyz", "rpy_deg"}; reading it back gives X's rotation to ~1e-15 (also at gimbal lock).
nlohmann::json pose_to_json_rpy_deg(const Pose& X);

/// {"xyz": [m], "quat_wxyz": [w, x, y, z]}, both keys required; the quaternion's norm must be
/// within kQuaternionNormTolerance of 1 and is normalised.
/// @throws InputError for a non-object, an unknown or missing key, a wrong length, a non-finite
///         number, or a quaternion that is not near unit norm (path ".../quat_wxyz").
Pose pose_from_json_quat_wxyz(const nlohmann::json& j, const std::string& file,
                              const std::string& json_path);

/// Writes {"xyz", "quat_wxyz"} with w >= 0 (quat_wxyz() of pose.h), full double precision.
nlohmann::json pose_to_json_quat_wxyz(const Pose& X);

/// Roll, pitch, yaw in radians with R = Rz(yaw) Ry(pitch) Rx(roll); pitch in [-pi/2, pi/2],
/// roll and yaw in (-pi, pi]. At gimbal lock (|pitch| = pi/2) roll is set to 0.
/// `R` must be a rotation matrix.
Eigen::Vector3d rpy_rad_from_rotation(const Eigen::Matrix3d& R);

/// {"min": [3], "max": [3]}, both required; min < max on every axis.
/// @throws InputError naming "json_path/min" etc. for a missing or malformed key, an unknown key,
///         or "json_path" when some min >= max.
Aabb aabb_from_json(const nlohmann::json& j, const std::string& file, const std::string& json_path);
nlohmann::json aabb_to_json(const Aabb& box);

}  // namespace insitu
