#include "pipeline/html.h"

#include <cctype>
#include <cstdio>
#include <set>
#include <stdexcept>

namespace insitu {

std::string html_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(std::string_view bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8) | static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  return buffer;
}

std::string fill_template(std::string_view page, const std::map<std::string, std::string>& values) {
  std::string out;
  std::set<std::string> used;
  std::size_t at = 0;
  while (true) {
    const std::size_t open = page.find("{{", at);
    out.append(page.substr(at, open == std::string_view::npos ? std::string_view::npos : open - at));
    if (open == std::string_view::npos) break;
    std::size_t end = open + 2;
    while (end < page.size() && (std::islower(static_cast<unsigned char>(page[end])) ||
                                 std::isdigit(static_cast<unsigned char>(page[end])) || page[end] == '_'))
      ++end;
    const std::string name(page.substr(open + 2, end - open - 2));
    if (name.empty() || page.substr(end, 2) != "}}")
      throw std::logic_error("page template: \"{{\" at offset " + std::to_string(open) +
                             " starts no placeholder");
    const auto value = values.find(name);
    if (value == values.end()) throw std::logic_error("page template: no value for {{" + name + "}}");
    out += value->second;
    used.insert(name);
    at = end + 2;
  }
  for (const auto& [name, value] : values)
    if (!used.count(name)) throw std::logic_error("page template: no placeholder {{" + name + "}}");
  return out;
}

}  // namespace insitu
