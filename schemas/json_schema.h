#pragma once
/// @file
/// JSON Schema validation (valijson) with errors that name the file and the JSON path.

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace insitu {

/// Validates `document` against the JSON Schema (draft 7) text `schema_json` (valijson, strict
/// types: 2.0 is not an "integer"). Only local "$ref"s ("#/$defs/x") are resolved.
/// @throws InputError(file, json_pointer, message) for the most specific violation (the deepest;
///         at equal depth a wrong type, then a failed oneOf, then the first reported). The
///         pointer is RFC 6901 ("" for the document itself). Messages:
///           /robot/presett: unknown key "presett" (did you mean "preset"?)
///           /extra: unknown key "extra" (allowed: "name", "robot", ...)
///           /name: missing required key "name"            (the missing key's own path)
///           /scanner/fov_deg: expected number, got string "45"
///           /scanner/width: must be at least 1, got 0      (also: at most, greater/less than)
///           /robot/dh: expected exactly 6 items, got 5     (also: at least / at most N items)
///           /robot/preset: expected one of "ur5e", "ur10e", got "ur3"
///           /robot: "dh" requires "joint_limits_deg", which is missing   (dependencies)
///           /name: must not be empty                       (minLength 1)
///         A failed oneOf says the schema node's "x-oneOf-message" (an insitu extension keyword,
///         ignored by other validators), or else "matches none / more than one of the allowed
///         forms". Any other constraint gives valijson's own description.
/// @throws std::logic_error if `schema_json` is not a valid schema (a bug, not bad input).
void validate_json(const nlohmann::json& document, std::string_view schema_json,
                   const std::string& file);

/// Parses JSON text.
/// @throws InputError(file, "line L, column C", message) on a syntax error; L and C (1-based,
///         C in bytes) are where the parser stopped: the end of the offending token, e.g.
///         "scene.json: line 4, column 13: syntax error while parsing object - unexpected string
///         literal; expected '}'".
/// @throws InputError(file, json_pointer, "duplicate key \"k\"") for a key given twice in one
///         object (nlohmann would keep the last silently).
/// @throws InputError(file, "", "invalid JSON: number overflow parsing '1e400'") and the like.
nlohmann::json parse_json_text(const std::string& text, const std::string& file);

/// Reads and parses a JSON file. @throws InputError(file, "", "cannot open ...") if unreadable.
nlohmann::json read_json_file(const std::string& file);

}  // namespace insitu
