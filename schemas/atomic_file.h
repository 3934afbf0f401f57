#pragma once
/// @file
/// Writing files so that a crash never leaves a half-written one under the final name.

#include <filesystem>
#include <functional>
#include <ostream>
#include <string_view>

namespace insitu {

/// Writes `file` through `write` into a temporary file beside it ("<name>.tmp.<pid>"), flushes
/// and fsyncs it, then renames it over `file` (and fsyncs the folder). On any failure the
/// temporary is removed and `file` is left as it was. @throws std::runtime_error naming the file.
void write_file_atomically(const std::filesystem::path& file,
                           const std::function<void(std::ostream&)>& write);

/// Convenience: the whole content at once.
void write_file_atomically(const std::filesystem::path& file, std::string_view content);

}  // namespace insitu
