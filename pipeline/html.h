#pragma once
/// @file
/// Text helpers of the HTML pages insitu writes (report.html, compare.html): escaping, base64
/// for data: URIs, fixed-point numbers, and the pages' templates (web/*.html, embedded into the
/// binary by pipeline/web_assets.h) filled by named placeholders.

#include <map>
#include <string>
#include <string_view>

namespace insitu {

/// `text` with &, <, > and " replaced by entities: safe inside an element or a quoted attribute.
std::string html_escape(std::string_view text);

/// Standard base64 (RFC 4648, with '=' padding) of `bytes`.
std::string base64(std::string_view bytes);

/// `value` with `decimals` digits after the point ("%.*f").
std::string fixed(double value, int decimals);

/// `page` with every placeholder `{{name}}` (name: lower-case letters, digits, '_') replaced by
/// values.at(name), inserted as given (escape it first where it is text). The values are not
/// searched for placeholders.
/// @throws std::logic_error if a placeholder has no value or a value no placeholder, or if "{{"
///         does not start a placeholder: the template and its caller disagree.
std::string fill_template(std::string_view page, const std::map<std::string, std::string>& values);

}  // namespace insitu
