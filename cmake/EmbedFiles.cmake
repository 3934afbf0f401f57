# cmake -DOUT=header.h -DFILES="a.schema.json;b.schema.json" -P EmbedFiles.cmake
# Writes a header with one `inline constexpr std::string_view kSchema_<stem>` per file.
set(text "#pragma once\n// Generated from schemas/*.schema.json by cmake/EmbedFiles.cmake. Do not edit.\n#include <string_view>\nnamespace insitu::embedded {\n")
foreach(f ${FILES})
  get_filename_component(stem ${f} NAME)
  string(REPLACE ".schema.json" "" stem ${stem})
  string(MAKE_C_IDENTIFIER ${stem} id)
  file(READ ${f} content)
  string(APPEND text "inline constexpr std::string_view kSchema_${id} = R\"insitu_schema(${content})insitu_schema\";\n")
endforeach()
string(APPEND text "}  // namespace insitu::embedded\n")
file(WRITE ${OUT}.tmp "${text}")
file(RENAME ${OUT}.tmp ${OUT})
