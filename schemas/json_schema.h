#pragma once
/// @file
/// JSON Schema validation (valijson) with errors that name the file and the JSON path.

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace insitu {

/// Validates `document` against the JSON Schema (draft 7) text `schema_json` (valijson, strict
/// types: 2.0 is not an "integer"). Only local "$ref"s ("#/$defs/x") are resolved.
///
/// valijson decides whether the document is valid and where it fails (its error contexts are
/// JSON paths); the message is insitu's own, made from the schema keyword the failing value
/// breaks, never from valijson's English descriptions. Of valijson's failing places the
/// deepest is explained first (a failure also fails every enclosing value); within one place the
/// keywords are judged in the order of the list below.
/// @throws InputError(file, json_pointer, message). The pointer is RFC 6901 ("" for the
///         document itself). Messages, by keyword:
///           type:        /scanner/fov_deg: expected number, got string "45"
///           enum:        /robot/preset: expected one of "ur5e", "ur10e", got "ur3"
///           additionalProperties false (the unknown key's own path):
///                        /robot/presett: unknown key "presett" (did you mean "preset"?)
///                        /extra: unknown key "extra" (allowed: "name", "robot", ...)
///           required:    /name: missing required key "name"   (the missing key's own path)
///           oneOf:       the schema node's "x-oneOf-message" (an insitu extension keyword,
///                        ignored by validators), else "matches none of the allowed forms" or
///                        "matches more than one of the allowed forms"
///           dependencies (arrays of keys):
///                        /robot: "dh" requires "joint_limits_deg", which is missing
///           minimum, exclusiveMinimum, maximum, exclusiveMaximum:
///                        /scanner/width: must be at least 1, got 0   (greater than, at most,
///                        less than)
///           minLength:   /name: must not be empty  (or: must be at least N characters long)
///           minItems, maxItems:
///                        /robot/dh: expected exactly 6 items, got 5  (at least / at most N)
///         The subschema of a value is found through properties, additionalProperties, items
///         (a single schema) and $ref; a oneOf's alternatives are judged whole by valijson, so
///         they are best kept to key sets ({"required": [...]}), as in insitu's schemas. A
///         failure none of these keywords explains reads "does not match the schema" at
///         valijson's deepest failing place; tests/schemas/json_schema_test.cpp checks that
///         insitu's schema files use no other keyword.
/// @throws std::logic_error if `schema_json` is not a valid schema (a bug, not bad input).
///
/// Each distinct `schema_json` text is parsed once per process, on first use, and kept until
/// exit (the schemas are a fixed few: the embedded files and the executor protocol's
/// definitions), so validating a protocol message does not parse its schema again. Safe to
/// call from several threads at once: the cache is guarded by a mutex, a parsed schema is never
/// changed afterwards, and each call has its own valijson::Validator.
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
