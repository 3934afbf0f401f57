#include "pipeline/executor_protocol.h"

#include <functional>
#include <map>
#include <stdexcept>

#include "schemas/embedded_schemas.h"
#include "schemas/error.h"
#include "schemas/json_schema.h"
#include "schemas/pose_json.h"

namespace insitu {

using nlohmann::json;

namespace {

// One self-contained schema per definition: {"$ref": "#/definitions/NAME", "definitions": ...}.
const std::map<std::string, std::string, std::less<>>& definition_schemas() {
  static const std::map<std::string, std::string, std::less<>> schemas = [] {
    std::map<std::string, std::string, std::less<>> out;
    const json doc = json::parse(embedded::kSchema_executor_protocol);
    for (auto it = doc.at("definitions").begin(); it != doc.at("definitions").end(); ++it) {
      const json schema = {{"$schema", doc.at("$schema")},
                           {"$ref", "#/definitions/" + it.key()},
                           {"definitions", doc.at("definitions")}};
      out.emplace(it.key(), schema.dump());
    }
    return out;
  }();
  return schemas;
}

}  // namespace

void validate_protocol_message(const json& message, std::string_view definition,
                               const std::string& file) {
  const auto& schemas = definition_schemas();
  const auto it = schemas.find(definition);
  if (it == schemas.end()) {
    throw std::invalid_argument("executor protocol: no definition \"" + std::string(definition) + "\"");
  }
  validate_json(message, it->second, file);
}

ProtocolResponse parse_protocol_response(const std::string& line, std::string_view op) {
  ProtocolResponse response;
  response.message = parse_json_text(line, "");
  const json& doc = response.message;
  const auto ok = doc.is_object() ? doc.find("ok") : doc.end();
  response.failure = doc.is_object() && ok != doc.end() && ok->is_boolean() && !ok->get<bool>();
  validate_protocol_message(doc, response.failure ? std::string("error_response") : std::string(op) + "_response", "");
  return response;
}

JointVector joints_from_response(const json& response) {
  JointVector q_rad{};
  const auto joints = response.find("joint_deg");
  if (joints == response.end()) throw InputError("", "/joint_deg", "missing required key \"joint_deg\"");
  for (std::size_t j = 0; j < q_rad.size(); ++j) {
    const std::string where = "/joint_deg/" + std::to_string(j);
    if (!joints->is_array() || j >= joints->size()) throw InputError("", where, "missing joint angle");
    q_rad[j] = deg_to_rad(finite_number_from_json((*joints)[j], "", where));
  }
  return q_rad;
}

MoveResponse move_response_from_json(const json& response) {
  MoveResponse move;
  move.reported_rad = joints_from_response(response);
  move.path_length_rad = response.at("path_length_rad").get<double>();
  move.reached = response.at("reached").get<bool>();
  move.message = response.value("message", std::string());
  if (response.contains("duration_s"))
    move.duration_s = finite_number_from_json(response["duration_s"], "", "/duration_s");
  return move;
}

ScanResponse scan_response_from_json(const json& response) {
  ScanResponse scan;
  scan.joint_rad = joints_from_response(response);
  scan.X_WS = pose_from_json_quat_wxyz(response.at("scanner_pose"), "", "/scanner_pose");
  scan.range_scale_m = response.at("range_scale_m").get<double>();
  scan.png = response.at("png").get<std::string>();
  if (response.contains("duration_s"))
    scan.duration_s = finite_number_from_json(response["duration_s"], "", "/duration_s");
  return scan;
}

RelocateResponse relocate_response_from_json(const json& response) {
  RelocateResponse relocate;
  relocate.reported_rad = joints_from_response(response);
  relocate.X_WB = pose_from_json_quat_wxyz(response.at("base"), "", "/base");
  relocate.moved = response.at("moved").get<bool>();
  relocate.message = response.value("message", std::string());
  if (response.contains("duration_s"))
    relocate.duration_s = finite_number_from_json(response["duration_s"], "", "/duration_s");
  return relocate;
}

}  // namespace insitu
