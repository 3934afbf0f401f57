#pragma once
/// @file
/// The one exception type for bad user input (scene files, datasets, range images, CLI values).
/// The CLI maps it to exit status 2; every other exception is an internal failure (exit 1).

#include <stdexcept>
#include <string>

namespace insitu {

/// Thrown for anything a user supplied that is wrong. `file` is the path of the offending file
/// (empty for a command-line value), `field` the JSON path (`/robot/preset`), a line (`line 12`)
/// or a field name; what() reads "FILE: FIELD: MESSAGE".
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string field, const std::string& message)
      : std::runtime_error(compose(file, field, message)),
        file_(std::move(file)),
        field_(std::move(field)) {}

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }

 private:
  static std::string compose(const std::string& file, const std::string& field,
                             const std::string& message) {
    std::string s;
    if (!file.empty()) s += file + ": ";
    if (!field.empty()) s += field + ": ";
    return s + message;
  }
  std::string file_;
  std::string field_;
};

}  // namespace insitu
