#pragma once
// Runs build/bin/insitu with arguments through the shell, for end-to-end tests of the CLI.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <memory>
#include <string>

namespace insitu::testing {

struct Outcome {
  int status = -1;     // the exit status, -1 if the program did not exit normally
  std::string output;  // stdout and stderr together
};

/// Runs `command` through the shell, stdout and stderr together.
inline Outcome run_command(const std::string& shell_command) {
  const std::string command = shell_command + " 2>&1";
  Outcome outcome;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(command.c_str(), "r"), pclose);
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe.get())) outcome.output += buffer.data();
  const int raw = pclose(pipe.release());
  outcome.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return outcome;
}

/// `args` is appended to the binary's path as shell words.
inline Outcome run_insitu(const std::string& args) {
  return run_command(std::string(INSITU_BINARY) + " " + args);
}

}  // namespace insitu::testing
