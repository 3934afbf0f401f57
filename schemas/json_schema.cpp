#include "schemas/json_schema.h"

#include <algorithm>
#include <cctype>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <regex>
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

// ---------------------------------------------------------------------------------------------
// JSON pointers

std::string escape_pointer_token(const std::string& token) {
  std::string out;
  for (char c : token) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

std::string to_pointer(const Tokens& tokens) {
  std::string out;
  for (const std::string& t : tokens) out += "/" + escape_pointer_token(t);
  return out;
}

// valijson's context is {"<root>", "[key]", "[3]", ...}. An object key and an array index are
// written alike, exactly as in a JSON pointer, so no information is lost.
Tokens tokens_from_context(const std::vector<std::string>& context) {
  Tokens tokens;
  for (std::size_t i = 1; i < context.size(); ++i) {
    const std::string& c = context[i];
    tokens.push_back(c.size() >= 2 ? c.substr(1, c.size() - 2) : c);
  }
  return tokens;
}

// The instance value at `tokens`, or nullptr if there is none.
const json* instance_at(const json& document, const Tokens& tokens) {
  const json* node = &document;
  for (const std::string& t : tokens) {
    if (node->is_object()) {
      auto it = node->find(t);
      if (it == node->end()) return nullptr;
      node = &*it;
    } else if (node->is_array()) {
      std::size_t index = 0;
      try {
        index = std::stoul(t);
      } catch (const std::exception&) {
        return nullptr;
      }
      if (index >= node->size()) return nullptr;
      node = &(*node)[index];
    } else {
      return nullptr;
    }
  }
  return node;
}

// ---------------------------------------------------------------------------------------------
// The schema nodes that apply at an instance location. valijson says *where* and *which kind*
// of constraint failed but not its parameters (the expected type, the allowed keys, the
// bound), so we walk the schema text along the same path to find them.

class SchemaWalker {
 public:
  explicit SchemaWalker(const json& root) : root_(root) {}

  /// Every schema object that applies at `tokens` of `document`, through $ref, allOf, anyOf,
  /// oneOf and if/then/else (the union over all branches: good enough to name expectations).
  std::vector<const json*> nodes_at(const json& document, const Tokens& tokens) const {
    std::vector<const json*> nodes;
    expand(&root_, 0, &nodes);
    const json* instance = &document;
    for (const std::string& token : tokens) {
      std::vector<const json*> next;
      for (const json* node : nodes) step(*node, instance, token, &next);
      nodes = std::move(next);
      instance = instance_at(*instance, {token});
      if (instance == nullptr || nodes.empty()) break;
    }
    return nodes;
  }

 private:
  void expand(const json* node, int depth, std::vector<const json*>* out) const {
    if (depth > 32 || node == nullptr || !node->is_object()) return;
    auto ref = node->find("$ref");
    if (ref != node->end() && ref->is_string()) {
      // Draft 7: the siblings of a $ref are ignored.
      expand(resolve(ref->get<std::string>()), depth + 1, out);
      return;
    }
    if (std::find(out->begin(), out->end(), node) != out->end()) return;
    out->push_back(node);
    for (const char* key : {"allOf", "anyOf", "oneOf"}) {
      auto it = node->find(key);
      if (it == node->end() || !it->is_array()) continue;
      for (const json& sub : *it) expand(&sub, depth + 1, out);
    }
    for (const char* key : {"then", "else"}) {
      auto it = node->find(key);
      if (it != node->end()) expand(&*it, depth + 1, out);
    }
  }

  const json* resolve(const std::string& ref) const {
    if (ref.empty() || ref[0] != '#') return nullptr;  // only local references are embedded
    try {
      return &root_.at(json::json_pointer(ref.substr(1)));
    } catch (const json::exception&) {
      return nullptr;
    }
  }

  void step(const json& node, const json* instance, const std::string& token,
            std::vector<const json*>* out) const {
    if (instance == nullptr) return;
    if (instance->is_object()) {
      auto props = node.find("properties");
      if (props != node.end() && props->is_object() && props->contains(token)) {
        expand(&(*props)[token], 0, out);
        return;
      }
      bool matched = false;
      auto patterns = node.find("patternProperties");
      if (patterns != node.end() && patterns->is_object()) {
        for (auto it = patterns->begin(); it != patterns->end(); ++it) {
          if (std::regex_search(token, std::regex(it.key()))) {
            expand(&it.value(), 0, out);
            matched = true;
          }
        }
      }
      auto additional = node.find("additionalProperties");
      if (!matched && additional != node.end()) expand(&*additional, 0, out);
    } else if (instance->is_array()) {
      std::size_t index = 0;
      try {
        index = std::stoul(token);
      } catch (const std::exception&) {
        return;
      }
      auto items = node.find("items");
      if (items == node.end()) return;
      if (items->is_object()) {
        expand(&*items, 0, out);
      } else if (items->is_array()) {
        if (index < items->size()) {
          expand(&(*items)[index], 0, out);
        } else if (auto extra = node.find("additionalItems"); extra != node.end()) {
          expand(&*extra, 0, out);
        }
      }
    }
  }

  const json& root_;
};

// The first value of `key` among `nodes`, or nullptr.
const json* find_keyword(const std::vector<const json*>& nodes, const char* key) {
  for (const json* node : nodes) {
    auto it = node->find(key);
    if (it != node->end()) return &*it;
  }
  return nullptr;
}

// ---------------------------------------------------------------------------------------------
// Human messages

std::string in_quotes(const std::string& s) { return json(s).dump(); }

std::string type_name(const json& v) {
  switch (v.type()) {
    case json::value_t::object: return "object";
    case json::value_t::array: return "array";
    case json::value_t::string: return "string";
    case json::value_t::boolean: return "boolean";
    case json::value_t::null: return "null";
    default: return "number";
  }
}

// "string \"abc\"", "number 2.5", "object": the value itself when it is short.
std::string describe_value(const json& v) {
  if (v.is_structured()) return type_name(v);
  std::string text = v.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return type_name(v) + " " + text;
}

std::string join(const std::vector<std::string>& items, const std::string& last_sep) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += (i + 1 == items.size()) ? last_sep : ", ";
    out += items[i];
  }
  return out;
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

std::string unknown_key_message(const std::string& key, const std::vector<const json*>& nodes) {
  std::vector<std::string> allowed;
  for (const json* node : nodes) {
    auto props = node->find("properties");
    if (props == node->end() || !props->is_object()) continue;
    for (auto it = props->begin(); it != props->end(); ++it) {
      if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end()) {
        allowed.push_back(it.key());
      }
    }
  }
  std::string message = "unknown key " + in_quotes(key);
  if (allowed.empty()) return message;
  std::string best;
  std::size_t best_distance = 3;  // suggest only close misspellings
  for (const std::string& a : allowed) {
    const std::size_t d = edit_distance(key, a);
    if (d < best_distance && d < a.size()) {
      best = a;
      best_distance = d;
    }
  }
  if (!best.empty()) return message + " (did you mean " + in_quotes(best) + "?)";
  std::vector<std::string> q;
  for (const std::string& a : allowed) q.push_back(in_quotes(a));
  return message + " (allowed: " + join(q, ", ") + ")";
}

std::string expected_types(const std::vector<const json*>& nodes) {
  std::vector<std::string> types;
  auto add = [&](const json& t) {
    if (t.is_string() && std::find(types.begin(), types.end(), t.get<std::string>()) == types.end()) {
      types.push_back(t.get<std::string>());
    }
  };
  for (const json* node : nodes) {
    auto it = node->find("type");
    if (it == node->end()) continue;
    if (it->is_array()) {
      for (const json& t : *it) add(t);
    } else {
      add(*it);
    }
  }
  return types.empty() ? "another type" : join(types, " or ");
}

// ", got string \"abc\"" (after a type) or ", got 2.5" (after a bound, where the type is right).
std::string got(const json* instance) {
  return instance != nullptr ? ", got " + describe_value(*instance) : "";
}
std::string got_value(const json* instance) {
  if (instance == nullptr) return "";
  return instance->is_structured() ? got(instance) : ", got " + instance->dump();
}

std::string bound_text(const std::vector<const json*>& nodes, const char* keyword,
                       const std::string& fallback) {
  const json* bound = find_keyword(nodes, keyword);
  return bound != nullptr && bound->is_number() ? bound->dump() : fallback;
}

// The number at the end of a valijson message such as "... greater than 1.000000".
std::string trailing_number(const std::string& description) {
  const std::size_t space = description.rfind(' ');
  std::string n = space == std::string::npos ? description : description.substr(space + 1);
  while (!n.empty() && (n.back() == '.' || n.back() == ' ')) n.pop_back();
  return n;
}

std::string items_message(const std::vector<const json*>& nodes, const json* instance,
                          bool too_few) {
  const json* min_items = find_keyword(nodes, "minItems");
  const json* max_items = find_keyword(nodes, "maxItems");
  const std::string count =
      instance != nullptr && instance->is_array() ? ", got " + std::to_string(instance->size()) : "";
  auto items = [](const json& n) { return n.dump() + (n == 1 ? " item" : " items"); };
  if (min_items != nullptr && max_items != nullptr && *min_items == *max_items) {
    return "expected exactly " + items(*min_items) + count;
  }
  if (too_few && min_items != nullptr) return "expected at least " + items(*min_items) + count;
  if (!too_few && max_items != nullptr) return "expected at most " + items(*max_items) + count;
  return too_few ? "too few items" + count : "too many items" + count;
}

bool starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// Between the first "'" and the last "'" of a valijson message.
std::string quoted_name(const std::string& description) {
  const std::size_t first = description.find('\'');
  const std::size_t last = description.rfind('\'');
  if (first == std::string::npos || last <= first) return "";
  return description.substr(first + 1, last - first - 1);
}

// valijson messages that only say "a child failed"; the child's own error is also reported.
bool is_wrapper(const std::string& d) {
  return starts_with(d, "Failed to validate against schema associated with property name") ||
         starts_with(d, "Failed to validate against schema associated with pattern") ||
         starts_with(d, "Failed to validate item #") ||
         starts_with(d, "Failed to validate against any child schemas allowed by oneOf") ||
         starts_with(d, "Failed to validate against any schemas allowed by anyOf") ||
         starts_with(d, "Failed to validate against additional properties schema") ||
         starts_with(d, "Failed to validate against a conditional schema") ||
         starts_with(d, "Failed to validate against dependent schema");
}

bool is_one_of_failure(const std::string& d) {
  return starts_with(d, "Failed to validate against any child schemas allowed by oneOf") ||
         starts_with(d, "Failed to validate against exactly one child schema");
}

struct Violation {
  Tokens tokens;          ///< where to point the user (an unknown key: the key itself)
  std::size_t depth = 0;  ///< how specific it is: the depth of the constraint that failed, +1
                          ///< for an unknown key (the key itself is the culprit)
  bool is_type = false;
  std::string message;
};

Violation translate(const valijson::ValidationResults::Error& error, const json& document,
                    const SchemaWalker& walker) {
  const std::string& d = error.description;
  Violation v;
  v.tokens = tokens_from_context(error.context);
  v.depth = v.tokens.size();
  const std::vector<const json*> nodes = walker.nodes_at(document, v.tokens);
  const json* instance = instance_at(document, v.tokens);

  if (starts_with(d, "Value type not permitted")) {
    v.is_type = true;
    v.message = "expected " + expected_types(nodes) + got(instance);
  } else if (starts_with(d, "Object contains a property that could not be validated")) {
    const std::string key = quoted_name(d.substr(d.rfind(": '") + 1));
    v.message = unknown_key_message(key, nodes);
    v.tokens.push_back(key);
    v.depth += 1;
  } else if (starts_with(d, "Missing required property")) {
    // Named at the missing key's path, but as specific as its parent (a oneOf of "required"
    // alternatives fails at the parent and should say so there).
    const std::string key = quoted_name(d);
    v.tokens.push_back(key);
    v.message = "missing required key " + in_quotes(key);
  } else if (starts_with(d, "Missing dependency")) {
    const std::string missing = quoted_name(d);
    std::string owner;
    if (const json* deps = find_keyword(nodes, "dependencies"); deps != nullptr && instance != nullptr) {
      for (auto it = deps->begin(); it != deps->end(); ++it) {
        if (instance->contains(it.key()) && it->is_array() &&
            std::find(it->begin(), it->end(), json(missing)) != it->end()) {
          owner = it.key();
          break;
        }
      }
    }
    v.message = owner.empty() ? "missing key " + in_quotes(missing)
                              : in_quotes(owner) + " requires " + in_quotes(missing) + ", which is missing";
  } else if (starts_with(d, "Failed to match against any enum values")) {
    std::vector<std::string> values;
    if (const json* e = find_keyword(nodes, "enum"); e != nullptr && e->is_array()) {
      for (const json& value : *e) values.push_back(value.dump());
    }
    v.message = "expected one of " + join(values, ", ") + got_value(instance);
  } else if (starts_with(d, "Expected number greater than or equal to")) {
    v.message = "must be at least " + bound_text(nodes, "minimum", trailing_number(d)) + got_value(instance);
  } else if (starts_with(d, "Expected number greater than")) {
    v.message = "must be greater than " + bound_text(nodes, "exclusiveMinimum", trailing_number(d)) +
                got_value(instance);
  } else if (starts_with(d, "Expected number less than or equal to")) {
    v.message = "must be at most " + bound_text(nodes, "maximum", trailing_number(d)) + got_value(instance);
  } else if (starts_with(d, "Expected number less than")) {
    v.message = "must be less than " + bound_text(nodes, "exclusiveMaximum", trailing_number(d)) +
                got_value(instance);
  } else if (starts_with(d, "Array should contain no fewer than")) {
    v.message = items_message(nodes, instance, true);
  } else if (starts_with(d, "Array should contain no more than") ||
             starts_with(d, "Array contains more items than allowed")) {
    v.message = items_message(nodes, instance, false);
  } else if (starts_with(d, "String should be no fewer than")) {
    const json* n = find_keyword(nodes, "minLength");
    v.message = n != nullptr && *n == 1 ? "must not be empty"
                                        : "must be at least " + trailing_number(d) + " characters long";
  } else if (is_one_of_failure(d)) {
    const json* custom = find_keyword(nodes, "x-oneOf-message");
    if (custom != nullptr && custom->is_string()) {
      v.message = custom->get<std::string>();
    } else if (starts_with(d, "Failed to validate against exactly one")) {
      v.message = "matches more than one of the allowed forms";
    } else {
      v.message = "matches none of the allowed forms";
    }
  } else {
    v.message = d;  // a constraint we do not use in our schemas; valijson's words
    if (!v.message.empty()) v.message[0] = static_cast<char>(std::tolower(v.message[0]));
    while (!v.message.empty() && v.message.back() == '.') v.message.pop_back();
  }
  return v;
}

// The most specific violation: the deepest; at equal depth a type error (nothing else there can
// be judged on a value of the wrong type), then a failed oneOf (its message names the
// alternatives, where its branches' "missing X" would mislead), then the first reported.
Violation most_specific(const valijson::ValidationResults& results, const json& document,
                        const SchemaWalker& walker) {
  std::vector<Violation> leaves;
  std::vector<Violation> one_ofs;
  for (const valijson::ValidationResults::Error& error : results) {
    if (is_one_of_failure(error.description)) {
      one_ofs.push_back(translate(error, document, walker));
      if (starts_with(error.description, "Failed to validate against exactly one")) {
        leaves.push_back(one_ofs.back());
      }
    } else if (!is_wrapper(error.description)) {
      leaves.push_back(translate(error, document, walker));
    }
  }
  if (leaves.empty() && !one_ofs.empty()) return one_ofs.front();
  if (leaves.empty()) return Violation{{}, 0, false, "does not match the schema"};

  std::size_t deepest = 0;
  for (const Violation& v : leaves) deepest = std::max(deepest, v.depth);
  const Violation* chosen = nullptr;
  for (const Violation& v : leaves) {
    if (v.depth == deepest && v.is_type) {
      chosen = &v;
      break;
    }
  }
  if (chosen == nullptr) {
    for (const Violation& v : one_ofs) {
      if (v.depth == deepest) {
        chosen = &v;
        break;
      }
    }
  }
  if (chosen == nullptr) {
    for (const Violation& v : leaves) {
      if (v.depth == deepest) {
        chosen = &v;
        break;
      }
    }
  }
  return *chosen;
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
  const json schema_doc = json::parse(schema_json);  // ours: a syntax error here is a bug
  valijson::Schema schema;
  valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
  const valijson::adapters::NlohmannJsonAdapter schema_adapter(schema_doc);
  try {
    parser.populateSchema(schema_adapter, schema);
  } catch (const std::exception& e) {
    throw std::logic_error(std::string("invalid JSON Schema: ") + e.what());
  }

  valijson::Validator validator(valijson::Validator::kStrongTypes);
  valijson::ValidationResults results;
  const valijson::adapters::NlohmannJsonAdapter target(document);
  if (validator.validate(schema, target, &results)) return;

  const Violation v = most_specific(results, document, SchemaWalker(schema_doc));
  throw InputError(file, to_pointer(v.tokens), v.message);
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
