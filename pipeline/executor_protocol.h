#pragma once
/// @file
/// The driver's side of the executor protocol (schemas/executor_protocol.schema.json) as plain
/// parsing: one response line in, a validated message or an InputError out. No process, no
/// file, no clock: ExternalExecutor (pipeline/external_executor.h) does the talking and turns
/// each InputError into ExecutorError::Reason::kMalformed; the fuzz target
/// fuzz/executor_response_fuzz.cpp feeds these functions hostile lines.
///
/// Depends on schemas/ only, so the fuzz build compiles this file alone beside insitu_schemas.

#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "schemas/pose.h"
#include "schemas/robot_config.h"

namespace insitu {

/// Validates one protocol message against `definition` of schemas/executor_protocol.schema.json
/// ("hello_request", "move_response", "error_response", ...).
/// @throws InputError(file, json_pointer, message) as validate_json();
///         std::invalid_argument for an unknown definition name.
void validate_protocol_message(const nlohmann::json& message, std::string_view definition,
                               const std::string& file);

/// One response line, parsed and validated.
struct ProtocolResponse {
  /// True for a well-formed {"ok": false, "error": "..."}: the driver reports a failure.
  bool failure = false;
  /// The response document: valid against error_response if `failure`, else OP_response.
  nlohmann::json message;
};

/// Parses the response line to request `op` ("hello", "move", "scan", "relocate", "bye"; the
/// line without its '\n'): JSON syntax (parse_json_text), then the schema definition
/// error_response when "ok" is false, else OP_response.
/// @throws InputError("", where, message) as parse_json_text() and validate_json();
///         std::invalid_argument for an op the protocol does not have.
ProtocolResponse parse_protocol_response(const std::string& line, std::string_view op);

/// The "joint_deg" of a validated hello, move, scan or relocate response, in radians.
/// @throws InputError("", "/joint_deg/J", ...) for a missing or non-finite angle.
JointVector joints_from_response(const nlohmann::json& response);

/// A validated move_response.
struct MoveResponse {
  JointVector reported_rad{};   ///< where the arm reports it stopped
  bool reached = true;
  double path_length_rad = 0.0;
  std::optional<double> duration_s;  ///< how long it took, when the driver says
  std::string message;          ///< the driver's, may be empty
};
/// @throws InputError as joints_from_response().
MoveResponse move_response_from_json(const nlohmann::json& response);

/// A validated scan_response, before its PNG is read.
struct ScanResponse {
  JointVector joint_rad{};      ///< as the robot reports it for this scan
  Pose X_WS = Pose::Identity(); ///< scanner pose in the world, as reported
  double range_scale_m = 0.0;   ///< metres per PNG sample (the schema makes it positive)
  std::string png;              ///< as sent: absolute, or relative to the working directory
  std::optional<double> duration_s;  ///< how long it took, when the driver says
};
/// @throws InputError as joints_from_response(), and pose_from_json_quat_wxyz() for
///         "/scanner_pose" (a quaternion far from unit norm, a non-finite number).
ScanResponse scan_response_from_json(const nlohmann::json& response);

/// A validated relocate_response.
struct RelocateResponse {
  bool moved = false;           ///< false: the base stands where it stood
  Pose X_WB = Pose::Identity(); ///< where the driver believes the base now stands (world)
  JointVector reported_rad{};   ///< the configuration the arm reports after it
  std::optional<double> duration_s;  ///< how long it took, when the driver says
  std::string message;          ///< the driver's, may be empty
};
/// @throws InputError as joints_from_response(), and pose_from_json_quat_wxyz() for "/base"
///         (a quaternion far from unit norm, a non-finite number).
RelocateResponse relocate_response_from_json(const nlohmann::json& response);

}  // namespace insitu
