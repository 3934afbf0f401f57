// The JSON Schema validator on small hand-written schemas and on insitu's own schema files:
// which violation is reported, where (the JSON pointer), and in what words (insitu's, never
// valijson's); concurrent use of one schema; and the syntax-error positions of parse_json_text.

#include "schemas/json_schema.h"

#include <filesystem>
#include <regex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "schemas/embedded_schemas.h"
#include "schemas/error.h"

namespace insitu {
namespace {

using nlohmann::json;

// Runs `body`, which must throw InputError; returns it for inspection.
template <typename F>
InputError expect_input_error(F&& body) {
  try {
    body();
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError thrown";
  return InputError("", "", "");
}

InputError validation_error(const char* document, const char* schema) {
  return expect_input_error([&] { validate_json(json::parse(document), schema, "t.json"); });
}

#define EXPECT_MATCHES(text, pattern) \
  EXPECT_TRUE(std::regex_search(std::string(text), std::regex(pattern))) << (text)

constexpr const char* kPersonSchema = R"({
  "type": "object",
  "additionalProperties": false,
  "required": ["name"],
  "properties": {
    "name": {"type": "string", "minLength": 1},
    "age": {"type": "integer", "minimum": 0, "maximum": 150},
    "height_m": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 3},
    "kind": {"enum": ["adult", "child"]},
    "position": {"type": "array", "minItems": 3, "maxItems": 3, "items": {"type": "number"}},
    "tags": {"type": "array", "minItems": 1, "items": {"type": "string"}},
    "address": {
      "type": "object",
      "additionalProperties": false,
      "properties": {"street": {"type": "string"}, "city": {"type": "string"}}
    },
    "a/b": {"type": "number"}
  }
})";

TEST(ValidateJson, AcceptsAValidDocument) {
  EXPECT_NO_THROW(validate_json(
      json::parse(R"({"name": "x", "age": 3, "position": [1, 2, 3], "address": {"city": "B"}})"),
      kPersonSchema, "t.json"));
}

TEST(ValidateJson, UnknownKeyNamesTheKeysOwnPathAndSuggestsTheNearestKey) {
  const InputError e = validation_error(R"({"name": "x", "adress": {}})", kPersonSchema);
  EXPECT_EQ(e.file(), "t.json");
  EXPECT_EQ(e.field(), "/adress");
  EXPECT_STREQ(e.what(), "t.json: /adress: unknown key \"adress\" (did you mean \"address\"?)");
}

TEST(ValidateJson, UnknownKeyFarFromAnyListsTheAllowedKeys) {
  const InputError e = validation_error(R"({"name": "x", "address": {"zzzzzz": 1}})", kPersonSchema);
  EXPECT_EQ(e.field(), "/address/zzzzzz");
  EXPECT_MATCHES(e.what(), R"(unknown key "zzzzzz" \(allowed: "city", "street"\))");
}

TEST(ValidateJson, WrongTypeNamesTheExpectedTypeAndTheValue) {
  const InputError e = validation_error(R"({"name": "x", "age": "three"})", kPersonSchema);
  EXPECT_EQ(e.field(), "/age");
  EXPECT_STREQ(e.what(), "t.json: /age: expected integer, got string \"three\"");

  const InputError f = validation_error(R"({"name": "x", "age": 2.5})", kPersonSchema);
  EXPECT_STREQ(f.what(), "t.json: /age: expected integer, got number 2.5");

  const InputError g = validation_error(R"({"name": "x", "address": [1]})", kPersonSchema);
  EXPECT_STREQ(g.what(), "t.json: /address: expected object, got array");
}

TEST(ValidateJson, MissingRequiredKeyIsNamedAtItsOwnPath) {
  const InputError e = validation_error(R"({"age": 3})", kPersonSchema);
  EXPECT_EQ(e.field(), "/name");
  EXPECT_STREQ(e.what(), "t.json: /name: missing required key \"name\"");
}

TEST(ValidateJson, BoundsAreStatedWithTheSchemasNumbers) {
  EXPECT_STREQ(validation_error(R"({"name": "x", "age": -1})", kPersonSchema).what(),
               "t.json: /age: must be at least 0, got -1");
  EXPECT_STREQ(validation_error(R"({"name": "x", "age": 151})", kPersonSchema).what(),
               "t.json: /age: must be at most 150, got 151");
  EXPECT_STREQ(validation_error(R"({"name": "x", "height_m": 0})", kPersonSchema).what(),
               "t.json: /height_m: must be greater than 0, got 0");
  EXPECT_STREQ(validation_error(R"({"name": "x", "height_m": 3})", kPersonSchema).what(),
               "t.json: /height_m: must be less than 3, got 3");
  EXPECT_STREQ(validation_error(R"({"name": ""})", kPersonSchema).what(),
               "t.json: /name: must not be empty");
}

TEST(ValidateJson, ArrayLengths) {
  EXPECT_STREQ(validation_error(R"({"name": "x", "position": [1, 2]})", kPersonSchema).what(),
               "t.json: /position: expected exactly 3 items, got 2");
  EXPECT_STREQ(validation_error(R"({"name": "x", "position": [1, 2, 3, 4]})", kPersonSchema).what(),
               "t.json: /position: expected exactly 3 items, got 4");
  EXPECT_STREQ(validation_error(R"({"name": "x", "tags": []})", kPersonSchema).what(),
               "t.json: /tags: expected at least 1 item, got 0");
}

TEST(ValidateJson, ArrayElementPathsAreIndices) {
  const InputError e = validation_error(R"({"name": "x", "position": [1, "2", 3]})", kPersonSchema);
  EXPECT_EQ(e.field(), "/position/1");
  EXPECT_MATCHES(e.what(), "expected number, got string");
}

TEST(ValidateJson, EnumListsTheAllowedValues) {
  const InputError e = validation_error(R"({"name": "x", "kind": "adlt"})", kPersonSchema);
  EXPECT_STREQ(e.what(), "t.json: /kind: expected one of \"adult\", \"child\", got \"adlt\"");
}

TEST(ValidateJson, PointerTokensAreEscaped) {
  const InputError e = validation_error(R"({"name": "x", "a/b": "s"})", kPersonSchema);
  EXPECT_EQ(e.field(), "/a~1b");  // RFC 6901
}

TEST(ValidateJson, TheDeepestViolationIsReported) {
  // The missing "name" is at depth 0; the wrong street type at depth 2 is more specific.
  const InputError e = validation_error(R"({"address": {"street": 5}})", kPersonSchema);
  EXPECT_EQ(e.field(), "/address/street");
}

TEST(ValidateJson, RootTypeErrorHasNoPath) {
  const InputError e = validation_error("[1, 2]", kPersonSchema);
  EXPECT_EQ(e.field(), "");
  EXPECT_STREQ(e.what(), "t.json: expected object, got array");
}

// $defs, $ref, oneOf of "required" alternatives with the x-oneOf-message extension, and
// dependencies: the constructs the scene schema uses.
constexpr const char* kShapeSchema = R"({
  "type": "object",
  "additionalProperties": false,
  "properties": {
    "shapes": {"type": "array", "items": {"$ref": "#/$defs/shape"}},
    "arm": {
      "type": "object",
      "additionalProperties": false,
      "properties": {"preset": {"type": "string"}, "dh": {"type": "array"},
                     "limits": {"type": "array"}},
      "oneOf": [{"required": ["preset"]}, {"required": ["dh"]}],
      "dependencies": {"dh": ["limits"], "limits": ["dh"]}
    }
  },
  "$defs": {
    "shape": {
      "type": "object",
      "additionalProperties": false,
      "properties": {
        "box": {"type": "object", "additionalProperties": false, "required": ["size"],
                "properties": {"size": {"type": "number"}}},
        "ball": {"type": "object", "additionalProperties": false, "required": ["radius"],
                 "properties": {"radius": {"type": "number"}}},
        "pose": {"$ref": "#/$defs/pose"}
      },
      "oneOf": [{"required": ["box"]}, {"required": ["ball"]}],
      "x-oneOf-message": "needs exactly one of box, ball"
    },
    "pose": {
      "type": "object",
      "additionalProperties": false,
      "properties": {"xyz": {"type": "array"}}
    }
  }
})";

InputError shape_error(const char* document) { return validation_error(document, kShapeSchema); }

TEST(ValidateJson, OneOfFailuresUseTheSchemasMessage) {
  const InputError both = shape_error(R"({"shapes": [{"box": {"size": 1}, "ball": {"radius": 1}}]})");
  EXPECT_STREQ(both.what(), "t.json: /shapes/0: needs exactly one of box, ball");
  const InputError none = shape_error(R"({"shapes": [{"box": {"size": 1}}, {"pose": {}}]})");
  EXPECT_STREQ(none.what(), "t.json: /shapes/1: needs exactly one of box, ball");
}

TEST(ValidateJson, OneOfWithoutMessageHasAGenericOne) {
  const InputError e = shape_error(R"({"arm": {"limits": [], "dh": [], "preset": "x"}})");
  EXPECT_STREQ(e.what(), "t.json: /arm: matches more than one of the allowed forms");
}

TEST(ValidateJson, ErrorsInsideOneOfAlternativesStaySpecific) {
  // The misspelt key is reported, not the oneOf that (also) fails one level up.
  const InputError misspelt = shape_error(R"({"shapes": [{"bx": {"size": 1}}]})");
  EXPECT_STREQ(misspelt.what(), "t.json: /shapes/0/bx: unknown key \"bx\" (did you mean \"box\"?)");
  // Inside a $ref'd definition.
  const InputError inner = shape_error(R"({"shapes": [{"box": {"sise": 1}}]})");
  EXPECT_STREQ(inner.what(), "t.json: /shapes/0/box/sise: unknown key \"sise\" (did you mean \"size\"?)");
  const InputError nested = shape_error(R"({"shapes": [{"ball": {"radius": 1}, "pose": {"xzy": []}}]})");
  EXPECT_EQ(nested.field(), "/shapes/0/pose/xzy");
  const InputError type = shape_error(R"({"shapes": [{"ball": {"radius": "big"}}]})");
  EXPECT_STREQ(type.what(), "t.json: /shapes/0/ball/radius: expected number, got string \"big\"");
  const InputError missing = shape_error(R"({"shapes": [{"ball": {}}]})");
  EXPECT_STREQ(missing.what(), "t.json: /shapes/0/ball/radius: missing required key \"radius\"");
}

TEST(ValidateJson, DependenciesNameBothKeys) {
  const InputError e = shape_error(R"({"arm": {"dh": []}})");
  EXPECT_STREQ(e.what(), "t.json: /arm: \"dh\" requires \"limits\", which is missing");
}

TEST(ValidateJson, AFailedOneOfIsReportedBeforeADependency) {
  // Both alternatives given, one of them incomplete: the oneOf says what to give instead.
  const InputError e = shape_error(R"({"arm": {"dh": [], "preset": "x"}})");
  EXPECT_STREQ(e.what(), "t.json: /arm: matches more than one of the allowed forms");
}

TEST(ValidateJson, AnInvalidSchemaIsALogicError) {
  EXPECT_THROW(validate_json(json::object(), R"({"minimum": "zero"})", "t.json"), std::logic_error);
}

TEST(ValidateJson, AnInvalidSchemaStaysALogicErrorOnEveryCall) {
  // A schema that fails to parse is not cached as if it had.
  for (int i = 0; i < 2; ++i) {
    EXPECT_THROW(validate_json(json::object(), R"({"maximum": "ten"})", "t.json"), std::logic_error);
  }
  EXPECT_THROW(validate_json(json::object(), "{", "t.json"), std::logic_error);
}

TEST(ValidateJson, OneSchemaServesSeveralThreadsAtOnce) {
  // A schema text no other test uses, so the threads race to parse it first.
  const std::string schema = R"({"type": "object", "properties": {"n": {"type": "integer", "maximum": 9}}})";
  std::vector<std::string> messages(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < messages.size(); ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 50; ++i) {
        validate_json(json{{"n", 3}}, schema, "t.json");
        try {
          validate_json(json{{"n", 10 + static_cast<int>(t)}}, schema, "t.json");
        } catch (const InputError& e) {
          messages[t] = e.what();
        }
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (std::size_t t = 0; t < messages.size(); ++t) {
    EXPECT_EQ(messages[t], "t.json: /n: must be at most 9, got " + std::to_string(10 + t));
  }
}

// ---------------------------------------------------------------------------------------------
// insitu's schema files: every kind of error, with its path and reason.

// A self-contained schema for one definition of the executor protocol, built the way
// pipeline/executor_protocol.cpp builds it.
std::string protocol_schema(const char* definition) {
  const json doc = json::parse(embedded::kSchema_executor_protocol);
  return json{{"$schema", doc.at("$schema")},
              {"$ref", std::string("#/definitions/") + definition},
              {"definitions", doc.at("definitions")}}
      .dump();
}

constexpr const char* kScene = R"({
  "name": "s", "robot": {"preset": "ur5e"},
  "workspace": {"min": [-1, -1, 0], "max": [1, 1, 1]},
  "object_bbox": {"min": [0, 0, 0], "max": [0.5, 0.5, 0.5]},
  "objects": [{"sphere": {"radius": 0.1}}]
})";
constexpr const char* kDataset = R"({
  "scanner": {}, "workspace": {"min": [-1, -1, 0], "max": [1, 1, 1]},
  "object_bbox": {"min": [0, 0, 0], "max": [0.5, 0.5, 0.5]},
  "scans": [{"file": "scans/0000.png", "scanner_pose": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]},
             "joint_deg": [0, 0, 0, 0, 0, 0]}]
})";

struct SchemaCase {
  const char* name;
  std::string schema;
  const char* document;  // valid; `pointer` is then set to `value`, or removed if it is null
  const char* pointer;
  json value;
  const char* field;    // where the error is reported
  const char* message;  // the whole message after "t.json: FIELD: "
};

std::vector<SchemaCase> schema_cases() {
  const std::string scene(embedded::kSchema_scene);
  const std::string dataset(embedded::kSchema_dataset);
  return {
      {"scene unknown key", scene, kScene, "/scanner/widht", 3, "/scanner/widht", "unknown key \"widht\" (did you mean \"width\"?)"},
      {"scene wrong type", scene, kScene, "/scanner/width", "256", "/scanner/width", "expected integer, got string \"256\""},
      {"scene out of range", scene, kScene, "/scanner/fov_deg", 180, "/scanner/fov_deg", "must be less than 180, got 180"},
      {"scene below minimum", scene, kScene, "/robot/joint_noise_deg", -1, "/robot/joint_noise_deg", "must be at least 0, got -1"},
      {"scene missing key", scene, kScene, "/workspace/max", nullptr, "/workspace/max", "missing required key \"max\""},
      {"scene bad enum", scene, kScene, "/robot/preset", "ur3", "/robot/preset", "expected one of \"ur5e\", \"ur10e\", got \"ur3\""},
      {"scene array length", scene, kScene, "/workspace/min", {0, 0}, "/workspace/min", "expected exactly 3 items, got 2"},
      {"scene oneOf", scene, kScene, "/objects/0/box", json{{"size", {1, 1, 1}}}, "/objects/0",
       "a shape needs exactly one of \"box\", \"cylinder\", \"sphere\", \"mesh\" (and optionally \"pose\")"},
      {"dataset unknown key", dataset, kDataset, "/scans/0/knd", "modeling", "/scans/0/knd", "unknown key \"knd\" (did you mean \"kind\"?)"},
      {"dataset wrong type", dataset, kDataset, "/scans/0/view_flat_index", 1.5, "/scans/0/view_flat_index", "expected integer, got number 1.5"},
      {"dataset out of range", dataset, kDataset, "/scanner/breakdown_angle_deg", 91, "/scanner/breakdown_angle_deg", "must be at most 90, got 91"},
      {"dataset not positive", dataset, kDataset, "/range_scale_m", 0, "/range_scale_m", "must be greater than 0, got 0"},
      {"dataset missing key", dataset, kDataset, "/scans/0/scanner_pose/quat_wxyz", nullptr,
       "/scans/0/scanner_pose/quat_wxyz",       "missing required key \"quat_wxyz\""},
      {"dataset bad enum", dataset, kDataset, "/scans/0/kind", "final", "/scans/0/kind",
       "expected one of \"initial\", \"modeling\", \"exploration\", got \"final\""},
      {"dataset array length", dataset, kDataset, "/scans/0/joint_deg", {0, 0, 0, 0, 0, 0, 0}, "/scans/0/joint_deg",
       "expected exactly 6 items, got 7"},
      {"dataset array length through $ref", dataset, kDataset, "/workspace/max", json::array({1}), "/workspace/max", "expected exactly 3 items, got 1"},
      {"protocol unknown key", protocol_schema("hello_response"), R"({"ok": true, "protocol": 1, "joint_deg": [0, 0, 0, 0, 0, 0]})",
       "/joints", 0, "/joints", "unknown key \"joints\" (allowed: \"joint_deg\", \"ok\", \"protocol\", \"relocates\", \"timed_moves\")"},
      {"protocol wrong type", protocol_schema("move_response"),
       R"({"ok": true, "reached": true, "joint_deg": [0, 0, 0, 0, 0, 0], "path_length_rad": 0})", "/reached", "yes", "/reached",
       "expected boolean, got string \"yes\""},
      {"protocol out of range", protocol_schema("scan_request"), R"({"op": "scan", "index": 0})", "/index", -1, "/index",
       "must be at least 0, got -1"},
      {"protocol missing key", protocol_schema("scan_response"),
       R"({"ok": true, "png": "a.png", "range_scale_m": 0.0001, "joint_deg": [0, 0, 0, 0, 0, 0],
           "scanner_pose": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}})",
       "/png", nullptr, "/png", "missing required key \"png\""},
      {"protocol bad enum", protocol_schema("hello_request"), R"({"op": "hello", "protocol": 1})", "/protocol", 2, "/protocol",
       "expected one of 1, got 2"},
      {"protocol array length", protocol_schema("move_request"), R"({"op": "move", "path_deg": [[0, 0, 0, 0, 0, 0]]})",
       "/path_deg/0", {1, 2}, "/path_deg/0", "expected exactly 6 items, got 2"},
      {"protocol empty string", protocol_schema("error_response"), R"({"ok": false, "error": "e"})", "/error", "", "/error",
       "must not be empty"},
  };
}

// Each case's document, checked valid first, then broken as the case says.
InputError schema_case_error(const SchemaCase& c) {
  json doc = json::parse(c.document);
  EXPECT_NO_THROW(validate_json(doc, c.schema, "t.json")) << c.name;
  const json::json_pointer pointer(c.pointer);
  if (c.value.is_null()) {
    doc.at(pointer.parent_pointer()).erase(pointer.back());
  } else {
    doc[pointer] = c.value;
  }
  return expect_input_error([&] { validate_json(doc, c.schema, "t.json"); });
}

TEST(SchemaFiles, EveryErrorKindNamesThePathAndTheReason) {
  for (const SchemaCase& c : schema_cases()) {
    const InputError e = schema_case_error(c);
    EXPECT_EQ(e.field(), c.field) << c.name;
    EXPECT_EQ(std::string(e.what()), std::string("t.json: ") + c.field + ": " + c.message) << c.name;
  }
}

// valijson's own descriptions, as written in <valijson/validation_visitor.hpp>: none may reach a
// user, since insitu words every message itself.
TEST(SchemaFiles, NoMessageIsValijsonsEnglish) {
  const char* const valijson_phrases[] = {
      "Failed to", "Value type not permitted", "Missing required property", "Missing dependency",
      "Object contains a property", "Expected number", "Array should contain", "Array contains more items",
      "String should be", "enum values", "constraint", "child schema"};
  std::vector<std::string> messages;
  for (const SchemaCase& c : schema_cases()) messages.push_back(schema_case_error(c).what());
  for (const char* document : {R"({"name": ""})", R"({"name": "x", "age": 2.5})", R"({"name": "x", "tags": []})",
                               R"({"name": "x", "height_m": 3})", "[]"}) {
    messages.push_back(validation_error(document, kPersonSchema).what());
  }
  for (const char* document : {R"({"arm": {"dh": []}})", R"({"arm": {"limits": [], "dh": [], "preset": "x"}})",
                               R"({"arm": {}})", R"({"shapes": [{}]})"}) {
    messages.push_back(validation_error(document, kShapeSchema).what());
  }
  for (const std::string& message : messages) {
    for (const char* phrase : valijson_phrases) {
      EXPECT_EQ(message.find(phrase), std::string::npos) << message;
    }
  }
}

// The keywords validate_json() explains (json_schema.h), and the annotations and containers it
// reads or skips. A schema keyword outside these would give "does not match the schema".
void collect_keywords(const json& schema, std::set<std::string>* keywords) {
  if (!schema.is_object()) return;
  for (const auto& [key, value] : schema.items()) {
    keywords->insert(key);
    if (key == "properties" || key == "$defs" || key == "definitions") {
      for (const auto& [name, subschema] : value.items()) collect_keywords(subschema, keywords);
    } else if (key == "items" || key == "additionalProperties") {
      collect_keywords(value, keywords);
    } else if (key == "oneOf") {
      for (const json& branch : value) collect_keywords(branch, keywords);
    }
  }
}

TEST(SchemaFiles, UseOnlyKeywordsWithInsitusOwnMessages) {
  const std::set<std::string> explained = {
      "type", "enum", "additionalProperties", "required", "dependencies", "minimum", "exclusiveMinimum",
      "maximum", "exclusiveMaximum", "minLength", "minItems", "maxItems", "oneOf", "x-oneOf-message",
      "properties", "items", "$ref", "$defs", "definitions", "$schema", "title", "description", "default"};
  for (const std::string_view text :
       {embedded::kSchema_scene, embedded::kSchema_dataset, embedded::kSchema_executor_protocol}) {
    std::set<std::string> used;
    collect_keywords(json::parse(text), &used);
    for (const std::string& keyword : used) EXPECT_TRUE(explained.count(keyword)) << keyword;
  }
}

TEST(ParseJsonText, SyntaxErrorsGiveLineAndColumn) {
  // Line 3 is `  "b": tru`; the lexer gives up at its end (column 11, the newline).
  const InputError e = expect_input_error(
      [] { parse_json_text("{\n  \"a\": 1,\n  \"b\": tru\n}", "s.json"); });
  EXPECT_EQ(e.file(), "s.json");
  EXPECT_EQ(e.field(), "line 3, column 11");
  EXPECT_MATCHES(e.what(), "^s\\.json: line 3, column 11: syntax error while parsing value");

  // A trailing comma: the '}' at line 4, column 1.
  const InputError f = expect_input_error(
      [] { parse_json_text("{\n  \"a\": 1,\n  \"b\": 2,\n}\n", "s.json"); });
  EXPECT_EQ(f.field(), "line 4, column 1");
  EXPECT_MATCHES(f.what(), "unexpected '\\}'; expected string literal");

  const InputError g = expect_input_error([] { parse_json_text("", "s.json"); });
  EXPECT_EQ(g.field(), "line 1, column 1");
  EXPECT_MATCHES(g.what(), "unexpected end of input");

  const InputError h = expect_input_error([] { parse_json_text("{\"a\" 1}", "s.json"); });
  EXPECT_EQ(h.field(), "line 1, column 6");
}

TEST(ParseJsonText, NumberOverflowIsAnInputError) {
  const InputError e = expect_input_error([] { parse_json_text("[1e400]", "s.json"); });
  EXPECT_MATCHES(e.what(), "^s\\.json: invalid JSON: number overflow parsing '1e400'");
}

TEST(ParseJsonText, DuplicateKeysAreRejectedWithTheirPath) {
  const InputError e = expect_input_error(
      [] { parse_json_text(R"({"a": [1, {"x": 1}, {"b": {"y": 1, "y": 2}}]})", "s.json"); });
  EXPECT_EQ(e.field(), "/a/2/b/y");
  EXPECT_STREQ(e.what(), "s.json: /a/2/b/y: duplicate key \"y\"");
  // The same key in sibling objects is fine.
  EXPECT_NO_THROW(parse_json_text(R"({"a": [{"x": 1}, {"x": 2}], "b": {"x": [[], {"x": 3}]}})", "s.json"));
}

TEST(ParseJsonText, ParsesValidText) {
  const json j = parse_json_text(R"({"a": [1, 2.5, "s"], "b": {"c": null}})", "s.json");
  EXPECT_EQ(j["a"][1].get<double>(), 2.5);
  EXPECT_TRUE(j["b"]["c"].is_null());
}

TEST(ReadJsonFile, MissingFileNamesTheFile) {
  const std::string missing =
      (std::filesystem::temp_directory_path() / "insitu_no_such_file.json").string();
  const InputError e = expect_input_error([&] { read_json_file(missing); });
  EXPECT_EQ(e.file(), missing);
  EXPECT_MATCHES(e.what(), "cannot open");
}

}  // namespace
}  // namespace insitu
