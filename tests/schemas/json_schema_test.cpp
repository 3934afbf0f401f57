// The JSON Schema validator on small hand-written schemas: which violation is reported, where
// (the JSON pointer), and in what words; and the syntax-error positions of parse_json_text.

#include "schemas/json_schema.h"

#include <filesystem>
#include <regex>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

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

TEST(ValidateJson, AnInvalidSchemaIsALogicError) {
  EXPECT_THROW(validate_json(json::object(), R"({"minimum": "zero"})", "t.json"), std::logic_error);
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
