// The HTML pages' text helpers: base64 against RFC 4648's test vectors, escaping, and the
// template filler's errors for a template and a caller that disagree.

#include "pipeline/html.h"

#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace insitu {
namespace {

TEST(HtmlTest, Base64MatchesRfc4648) {
  // RFC 4648 section 10.
  const std::pair<const char*, const char*> vectors[] = {{"", ""},         {"f", "Zg=="},         {"fo", "Zm8="},
                                                         {"foo", "Zm9v"}, {"foob", "Zm9vYg=="}, {"fooba", "Zm9vYmE="},
                                                         {"foobar", "Zm9vYmFy"}};
  for (const auto& [text, encoded] : vectors) EXPECT_EQ(base64(text), encoded) << text;
  EXPECT_EQ(base64(std::string("\xff\xfe\x00", 3)), "//4A");
}

TEST(HtmlTest, EscapesMarkupAndQuotes) {
  EXPECT_EQ(html_escape("a<b> & \"c\" 'd'"), "a&lt;b&gt; &amp; &quot;c&quot; 'd'");
}

TEST(HtmlTest, FillsNamedPlaceholdersOnceAndChecksBothSides) {
  EXPECT_EQ(fill_template("<p>{{a}} and {{b_2}}, {{a}}</p>{ x }", {{"a", "{{b_2}}"}, {"b_2", "B"}}),
            "<p>{{b_2}} and B, {{b_2}}</p>{ x }");
  EXPECT_THROW(fill_template("{{a}}", {}), std::logic_error);                          // no value
  EXPECT_THROW(fill_template("{{a}}", {{"a", ""}, {"b", ""}}), std::logic_error);      // no placeholder
  EXPECT_THROW(fill_template("x {{ a }}", {{"a", ""}}), std::logic_error);             // not a placeholder
  EXPECT_THROW(fill_template("{{a}", {{"a", ""}}), std::logic_error);
}

}  // namespace
}  // namespace insitu
