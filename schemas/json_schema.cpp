#include "schemas/json_schema.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <vector>

// Without this valijson reports a bad schema by printing and calling abort(). Only this file
// includes valijson, so the macro is the same in every translation unit that sees it.
#define VALIJSON_USE_EXCEPTIONS 1
// GCC 12 reports a false -Wrestrict inside std::string as inlined into valijson's templates
// (GCC bug 105329); the templates are instantiated throughout this file, so it is off for all
// of it.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wrestrict"
#endif
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "schemas/error.h"

namespace insitu {
namespace {

using nlohmann::json;
using Tokens = std::vector<std::string>;

// RFC 6901: "~" and "/" in a token are escaped.
std::string to_pointer(const Tokens& tokens) {
  json::json_pointer pointer;
  for (const std::string& token : tokens) pointer /= token;
  return pointer.to_string();
}

std::string in_quotes(const std::string& s) { return json(s).dump(); }

std::string join(const std::vector<std::string>& items, const char* separator) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

// ---------------------------------------------------------------------------------------------
// Schemas, parsed once

struct CompiledSchema {
  json document;            // the schema text, parsed: what the messages are made from
  valijson::Schema schema;  // valijson's form of it: what decides validity
};

// Never freed: the schemas a process validates against are a fixed few (the embedded files, the
// protocol's definitions, the branches of their oneOfs), and callers keep references.
const CompiledSchema& compiled(std::string_view text) {
  static std::mutex mutex;
  static std::map<std::string, std::unique_ptr<const CompiledSchema>, std::less<>> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  if (const auto it = cache.find(text); it != cache.end()) return *it->second;
  auto entry = std::make_unique<CompiledSchema>();
  try {
    entry->document = json::parse(text);
    valijson::SchemaParser(valijson::SchemaParser::kDraft7)
        .populateSchema(valijson::adapters::NlohmannJsonAdapter(entry->document), entry->schema);
  } catch (const std::exception& e) {
    throw std::logic_error(std::string("invalid JSON Schema: ") + e.what());
  }
  return *cache.emplace(std::string(text), std::move(entry)).first->second;
}

// A Validator is cheap and keeps a regex cache, so each call has its own: the Schema is only
// read, which makes concurrent validations against one CompiledSchema safe.
bool conforms(const CompiledSchema& c, const json& document, valijson::ValidationResults* results) {
  valijson::Validator validator(valijson::Validator::kStrongTypes);
  return validator.validate(c.schema, valijson::adapters::NlohmannJsonAdapter(document), results);
}

// ---------------------------------------------------------------------------------------------
// Where a violation is: valijson's context, {"<root>", "[key]", "[3]", ...}, is a JSON pointer
// whose tokens are bracketed; an object key and an array index are written alike, as in a
// pointer, so no information is lost.

Tokens tokens_from_context(const std::vector<std::string>& context) {
  Tokens tokens;
  for (std::size_t i = 1; i < context.size(); ++i) {
    const std::string& c = context[i];
    tokens.push_back(c.size() >= 2 ? c.substr(1, c.size() - 2) : c);
  }
  return tokens;
}

const json* member(const json& object, const char* key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

// Follows local "$ref"s (draft 7: a $ref's siblings are ignored). nullptr for anything but an
// object schema.
const json* resolve(const json& root, const json* node) {
  for (int hops = 0; node != nullptr && node->is_object() && node->contains("$ref"); ++hops) {
    const json& ref = node->at("$ref");
    if (hops > 32 || !ref.is_string() || ref.get<std::string>().rfind('#', 0) != 0) return nullptr;
    const json::json_pointer pointer(ref.get<std::string>().substr(1));
    node = root.contains(pointer) ? &root.at(pointer) : nullptr;
  }
  return node != nullptr && node->is_object() ? node : nullptr;
}

struct Place {
  const json* instance = nullptr;
  const json* schema = nullptr;  // the subschema that applies to `instance`, or nullptr
};

// The instance at `tokens` and its subschema, reached through properties, additionalProperties
// and items as the validator does.
Place locate(const json& document, const json& root, const Tokens& tokens) {
  Place place{&document, resolve(root, &root)};
  for (const std::string& token : tokens) {
    const json::json_pointer step = json::json_pointer() / token;
    if (!place.instance->contains(step)) return {};
    const json* subschema = nullptr;
    if (place.schema != nullptr) {
      const json* properties = member(*place.schema, "properties");
      subschema = place.instance->is_array()                  ? member(*place.schema, "items")
                  : properties && properties->contains(token) ? &properties->at(token)
                                                              : member(*place.schema, "additionalProperties");
    }
    place = {&place.instance->at(step), resolve(root, subschema)};
  }
  return place;
}

// ---------------------------------------------------------------------------------------------
// What is wrong: the first keyword of the subschema that the instance breaks, in insitu's words.

// The value as JSON text, cut short: a message quotes it, whatever its size.
std::string short_dump(const json& v) {
  std::string text = v.dump();
  return text.size() > 40 ? text.substr(0, 37) + "..." : text;
}

// "string \"abc\"", "number 2.5", "object": after a type, the value's type and the value.
std::string describe_value(const json& v) {
  const char* type = v.is_object()    ? "object"
                     : v.is_array()   ? "array"
                     : v.is_string()  ? "string"
                     : v.is_boolean() ? "boolean"
                     : v.is_null()    ? "null"
                                      : "number";
  return v.is_structured() ? type : type + (" " + short_dump(v));
}

// ", got 2.5", ", got \"ur3\"": after a bound or an enum, where the type is right.
std::string got_value(const json& v) {
  return ", got " + (v.is_structured() ? describe_value(v) : short_dump(v));
}

bool has_type(const json& v, const std::string& type) {
  return type == "object" ? v.is_object() : type == "array" ? v.is_array()
       : type == "string" ? v.is_string() : type == "boolean" ? v.is_boolean()
       : type == "null" ? v.is_null() : type == "integer" ? v.is_number_integer()
       : type == "number" && v.is_number();
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// Suggests a close misspelling (at most 2 edits), else lists the allowed keys.
std::string unknown_key_message(const std::string& key, const json* properties) {
  std::string message = "unknown key " + in_quotes(key);
  if (properties == nullptr || properties->empty()) return message;
  std::vector<std::string> allowed;
  std::string best;
  std::size_t best_distance = 3;
  for (const auto& [name, subschema] : properties->items()) {
    allowed.push_back(in_quotes(name));
    const std::size_t d = edit_distance(key, name);
    if (d < best_distance && d < name.size()) {
      best = name;
      best_distance = d;
    }
  }
  if (!best.empty()) return message + " (did you mean " + in_quotes(best) + "?)";
  return message + " (allowed: " + join(allowed, ", ") + ")";
}

std::string items_message(const json* min_items, const json* max_items, std::size_t count) {
  auto items = [](const json& n) { return n.dump() + (n == 1 ? " item" : " items"); };
  const std::string got = ", got " + std::to_string(count);
  if (min_items != nullptr && max_items != nullptr && *min_items == *max_items) {
    return "expected exactly " + items(*min_items) + got;
  }
  const bool too_few = min_items != nullptr && count < min_items->get<std::size_t>();
  return too_few ? "expected at least " + items(*min_items) + got
                 : "expected at most " + items(*max_items) + got;
}

// valijson judges each alternative on its own, with the root's definitions for its $refs.
std::size_t matching_branches(const json& root, const json& one_of, const json& value) {
  std::size_t matched = 0;
  for (json branch : one_of) {
    for (const char* defs : {"$defs", "definitions"}) {
      if (branch.is_object() && root.contains(defs)) branch[defs] = root.at(defs);
    }
    matched += branch.is_boolean() ? branch.get<bool>() : conforms(compiled(branch.dump()), value, nullptr);
  }
  return matched;
}

struct Violation {
  Tokens where;  // the instance at fault; for a key that is missing or unknown, the key itself
  std::string message;
};

// The first keyword of `schema` that `value` (at `where`) breaks, in the order of json_schema.h.
std::optional<Violation> explain(const json& root, const json& schema, const json& value,
                                 const Tokens& where) {
  auto here = [&](std::string message) { return Violation{where, std::move(message)}; };
  auto at_key = [&](const std::string& key, std::string message) {
    Tokens tokens = where;
    tokens.push_back(key);
    return Violation{tokens, std::move(message)};
  };

  if (const json* type = member(schema, "type")) {
    std::vector<std::string> types;
    for (const json& t : type->is_array() ? *type : json::array({*type})) types.push_back(t.get<std::string>());
    auto is = [&](const std::string& t) { return has_type(value, t); };
    if (std::none_of(types.begin(), types.end(), is)) {
      return here("expected " + join(types, " or ") + ", got " + describe_value(value));
    }
  }
  if (const json* values = member(schema, "enum");
      values != nullptr && std::find(values->begin(), values->end(), value) == values->end()) {
    std::vector<std::string> allowed;
    for (const json& v : *values) allowed.push_back(v.dump());
    return here("expected one of " + join(allowed, ", ") + got_value(value));
  }
  if (value.is_object()) {
    const json* properties = member(schema, "properties");
    if (const json* extra = member(schema, "additionalProperties"); extra && *extra == false) {
      for (const auto& [key, v] : value.items()) {
        if (properties == nullptr || !properties->contains(key)) {
          return at_key(key, unknown_key_message(key, properties));
        }
      }
    }
    for (const json& key : schema.value("required", json::array())) {
      const std::string& name = key.get_ref<const std::string&>();
      if (!value.contains(name)) return at_key(name, "missing required key " + in_quotes(name));
    }
  }
  // Before dependencies: a oneOf of alternative key sets says what to give instead.
  if (const json* one_of = member(schema, "oneOf")) {
    if (const std::size_t matched = matching_branches(root, *one_of, value); matched != 1) {
      const json* custom = member(schema, "x-oneOf-message");
      return here(custom != nullptr ? custom->get<std::string>()
                  : matched == 0    ? "matches none of the allowed forms"
                                    : "matches more than one of the allowed forms");
    }
  }
  if (const json* dependencies = member(schema, "dependencies"); dependencies && value.is_object()) {
    for (const auto& [key, needed] : dependencies->items()) {
      if (!value.contains(key) || !needed.is_array()) continue;  // a schema dependency: unexplained
      for (const json& n : needed) {
        const std::string& name = n.get_ref<const std::string&>();
        if (!value.contains(name)) {
          return here(in_quotes(key) + " requires " + in_quotes(name) + ", which is missing");
        }
      }
    }
  }
  if (value.is_number()) {
    const double x = value.get<double>();
    const struct {
      const char* keyword;
      bool (*breaks)(double x, double bound);
      const char* words;
    } bounds[] = {{"minimum", [](double v, double b) { return v < b; }, "must be at least "},
                  {"exclusiveMinimum", [](double v, double b) { return v <= b; }, "must be greater than "},
                  {"maximum", [](double v, double b) { return v > b; }, "must be at most "},
                  {"exclusiveMaximum", [](double v, double b) { return v >= b; }, "must be less than "}};
    for (const auto& bound : bounds) {
      const json* b = member(schema, bound.keyword);
      if (b != nullptr && bound.breaks(x, b->get<double>())) {
        return here(bound.words + b->dump() + got_value(value));
      }
    }
  }
  if (const json* min_length = member(schema, "minLength"); min_length && value.is_string()) {
    // Characters, not bytes: the UTF-8 bytes that do not continue a character.
    const std::string& s = value.get_ref<const std::string&>();
    const auto length = std::count_if(s.begin(), s.end(), [](char c) { return (c & 0xC0) != 0x80; });
    if (length < min_length->get<std::int64_t>()) {
      return here(*min_length == 1 ? "must not be empty"
                                   : "must be at least " + min_length->dump() + " characters long");
    }
  }
  if (value.is_array()) {
    const json* min_items = member(schema, "minItems");
    const json* max_items = member(schema, "maxItems");
    if ((min_items && value.size() < min_items->get<std::size_t>()) ||
        (max_items && value.size() > max_items->get<std::size_t>())) {
      return here(items_message(min_items, max_items, value.size()));
    }
  }
  return std::nullopt;
}

// The most specific violation: valijson's failing places, deepest first (a failure deeper down
// also fails every enclosing object, and says more), explained by the first place whose
// subschema the value visibly breaks.
Violation most_specific(const valijson::ValidationResults& results, const json& document,
                        const json& root) {
  std::vector<Tokens> places;
  for (const valijson::ValidationResults::Error& error : results) {
    Tokens tokens = tokens_from_context(error.context);
    if (std::find(places.begin(), places.end(), tokens) == places.end()) places.push_back(std::move(tokens));
  }
  std::stable_sort(places.begin(), places.end(),
                   [](const Tokens& a, const Tokens& b) { return a.size() > b.size(); });
  for (const Tokens& tokens : places) {
    const Place place = locate(document, root, tokens);
    if (place.schema == nullptr) continue;
    if (auto violation = explain(root, *place.schema, *place.instance, tokens)) return *violation;
  }
  return {places.empty() ? Tokens{} : places.front(), "does not match the schema"};
}

// ---------------------------------------------------------------------------------------------
// Syntax

// Rejects duplicate keys (nlohmann keeps the last one silently, which hides a pasted-over key
// just like a misspelt one) while keeping track of the JSON pointer being parsed.
class DuplicateKeyCheck {
 public:
  explicit DuplicateKeyCheck(const std::string& file) : file_(file) {}

  bool operator()(int /*depth*/, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
        frames_.push_back({true, {}, "", 0});
        break;
      case json::parse_event_t::array_start:
        frames_.push_back({false, {}, "", 0});
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!frames_.empty()) frames_.pop_back();
        element_done();
        break;
      case json::parse_event_t::key: {
        Frame& top = frames_.back();
        const std::string key = parsed.get<std::string>();
        if (std::find(top.keys.begin(), top.keys.end(), key) != top.keys.end()) {
          Tokens tokens;
          for (std::size_t i = 0; i + 1 < frames_.size(); ++i) {
            tokens.push_back(frames_[i].is_object ? frames_[i].key : std::to_string(frames_[i].index));
          }
          tokens.push_back(key);
          throw InputError(file_, to_pointer(tokens), "duplicate key " + in_quotes(key));
        }
        top.keys.push_back(key);
        top.key = key;
        break;
      }
      case json::parse_event_t::value:
        element_done();
        break;
    }
    return true;
  }

 private:
  struct Frame {
    bool is_object;
    std::vector<std::string> keys;  // objects in scene files are small: a linear search is fine
    std::string key;                // the member being parsed
    std::size_t index;              // arrays: the element being parsed
  };
  void element_done() {
    if (!frames_.empty() && !frames_.back().is_object) ++frames_.back().index;
  }
  std::string file_;
  std::vector<Frame> frames_;
};

}  // namespace

void validate_json(const nlohmann::json& document, std::string_view schema_json,
                   const std::string& file) {
  const CompiledSchema& c = compiled(schema_json);
  valijson::ValidationResults results;
  if (conforms(c, document, &results)) return;
  const Violation v = most_specific(results, document, c.document);
  throw InputError(file, to_pointer(v.where), v.message);
}
nlohmann::json parse_json_text(const std::string& text, const std::string& file) {
  try {
    return json::parse(text, DuplicateKeyCheck(file));
  } catch (const json::parse_error& e) {
    // e.byte is the 1-based index of the last byte read, where the parser gave up.
    const std::size_t end = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    std::size_t line = 1;
    std::size_t line_start = 0;
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        line_start = i + 1;
      }
    }
    const std::size_t column = end - line_start + 1;
    // nlohmann's what(): "[json.exception.parse_error.101] parse error at line 3, column 5:
    // syntax error while parsing ...": keep what follows the position.
    std::string message = e.what();
    const std::size_t colon = message.find(": ", message.find("parse error"));
    if (colon != std::string::npos) message = message.substr(colon + 2);
    throw InputError(file, "line " + std::to_string(line) + ", column " + std::to_string(column),
                     message);
  } catch (const json::exception& e) {
    // e.g. "[json.exception.out_of_range.406] number overflow parsing '1e400'"
    std::string message = e.what();
    if (const std::size_t close = message.find("] "); close != std::string::npos) {
      message = message.substr(close + 2);
    }
    throw InputError(file, "", "invalid JSON: " + message);
  }
}

nlohmann::json read_json_file(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    std::error_code ec;
    const bool exists = std::filesystem::exists(file, ec);
    throw InputError(file, "", exists ? "cannot open the file for reading" : "cannot open: no such file");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(file, "", "read error");
  return parse_json_text(text.str(), file);
}

}  // namespace insitu
