#include "pipeline/external_executor.h"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <system_error>
#include <thread>

#include <nlohmann/json.hpp>

#include "schemas/dataset.h"
#include "schemas/error.h"
#include "schemas/pose.h"
#include "schemas/pose_json.h"

extern char** environ;

namespace insitu {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

Clock::duration to_duration(double seconds) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

// Milliseconds left until `deadline`, rounded up so that poll() never returns just before it;
// -1 once it has passed.
int poll_ms_until(Clock::time_point deadline) {
  const Clock::duration left = deadline - Clock::now();
  if (left <= Clock::duration::zero()) return -1;
  const auto ms = std::chrono::ceil<std::chrono::milliseconds>(left).count();
  return static_cast<int>(std::min<long long>(ms, INT_MAX));
}

void set_nonblocking(int fd) {
  const int flags = fcntl(fd, F_GETFL);
  if (flags < 0 || fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0) {
    throw std::system_error(errno, std::generic_category(), "fcntl(O_NONBLOCK)");
  }
}

void close_fd(int* fd) {
  if (*fd >= 0) close(*fd);
  *fd = -1;
}

// Blocks SIGPIPE on this thread while it writes to a pipe whose reader may be gone, and
// discards the SIGPIPE such a write raised (unless one was pending before): the write then just
// fails with EPIPE. A process-wide SIG_IGN would change the signal for the whole program.
class SigpipeBlock {
 public:
  SigpipeBlock() {
    sigemptyset(&pipe_);
    sigaddset(&pipe_, SIGPIPE);
    sigset_t pending;
    sigemptyset(&pending);
    sigpending(&pending);
    was_pending_ = sigismember(&pending, SIGPIPE) == 1;
    pthread_sigmask(SIG_BLOCK, &pipe_, &old_);
  }
  ~SigpipeBlock() {
    if (raised_ && !was_pending_) {
      const timespec zero{0, 0};
      while (sigtimedwait(&pipe_, nullptr, &zero) < 0 && errno == EINTR) {
      }
    }
    pthread_sigmask(SIG_SETMASK, &old_, nullptr);
  }
  SigpipeBlock(const SigpipeBlock&) = delete;
  SigpipeBlock& operator=(const SigpipeBlock&) = delete;
  void raised() { raised_ = true; }

 private:
  sigset_t pipe_;
  sigset_t old_;
  bool was_pending_ = false;
  bool raised_ = false;
};

std::string describe_exit(const siginfo_t& info) {
  switch (info.si_code) {
    case CLD_EXITED: return "status " + std::to_string(info.si_status);
    case CLD_KILLED:
    case CLD_DUMPED:
      return "killed by signal " + std::to_string(info.si_status) + ", " + strsignal(info.si_status);
    default: return "status unknown";
  }
}

// A line for a message: JSON-quoted (control characters and invalid UTF-8 made visible) and cut
// to a readable length.
std::string excerpt(const std::string& line) {
  constexpr std::size_t kMaxChars = 200;
  const bool cut = line.size() > kMaxChars;
  std::string text = json(cut ? line.substr(0, kMaxChars) : line)
                         .dump(-1, ' ', false, json::error_handler_t::replace);
  if (cut) text += "... (" + std::to_string(line.size()) + " bytes)";
  return text;
}

std::string format_seconds(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The child process: /bin/sh -c COMMAND in its own process group, stdin and stdout on pipes
// (non-blocking on our side, so every wait is a poll() bounded by a deadline).

class DriverProcess {
 public:
  enum class Io { kOk, kClosed, kTimeout, kTooLong };

  /// @throws std::system_error if the pipes or the process cannot be created.
  explicit DriverProcess(const std::string& command) {
    int to_child[2] = {-1, -1};
    int from_child[2] = {-1, -1};
    // O_CLOEXEC: neither this child nor any other the program starts inherits our ends.
    if (pipe2(to_child, O_CLOEXEC) != 0) throw std::system_error(errno, std::generic_category(), "pipe2");
    if (pipe2(from_child, O_CLOEXEC) != 0) {
      const int e = errno;
      close(to_child[0]);
      close(to_child[1]);
      throw std::system_error(e, std::generic_category(), "pipe2");
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, to_child[0], STDIN_FILENO);
    posix_spawn_file_actions_adddup2(&actions, from_child[1], STDOUT_FILENO);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sigset_t no_signals;
    sigemptyset(&no_signals);
    posix_spawnattr_setsigmask(&attr, &no_signals);
    sigset_t default_signals;
    sigemptyset(&default_signals);
    for (int s : {SIGPIPE, SIGTERM, SIGINT, SIGHUP}) sigaddset(&default_signals, s);
    posix_spawnattr_setsigdefault(&attr, &default_signals);
    posix_spawnattr_setpgroup(&attr, 0);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    std::string arg0 = "sh", arg1 = "-c", arg2 = command;
    char* argv[] = {arg0.data(), arg1.data(), arg2.data(), nullptr};
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, "/bin/sh", &actions, &attr, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attr);
    close(to_child[0]);
    close(from_child[1]);
    stdin_fd_ = to_child[1];
    stdout_fd_ = from_child[0];
    if (rc != 0) {
      close_fd(&stdin_fd_);
      close_fd(&stdout_fd_);
      throw std::system_error(rc, std::generic_category(), "posix_spawn /bin/sh");
    }
    pid_ = pid;
    try {
      set_nonblocking(stdin_fd_);
      set_nonblocking(stdout_fd_);
    } catch (...) {
      stop(std::chrono::seconds(1));
      throw;
    }
  }

  ~DriverProcess() {
    stop(std::chrono::seconds(1));
    close_fd(&stdin_fd_);
    close_fd(&stdout_fd_);
  }

  DriverProcess(const DriverProcess&) = delete;
  DriverProcess& operator=(const DriverProcess&) = delete;

  /// True until the child has been reaped.
  bool running() const { return pid_ > 0; }

  /// Writes all of `data` to the child's stdin by `deadline`. kClosed: the child's stdin is
  /// closed (it exited).
  Io write_all(const std::string& data, Clock::time_point deadline) {
    if (stdin_fd_ < 0) return Io::kClosed;
    SigpipeBlock block;
    std::size_t done = 0;
    while (done < data.size()) {
      const ssize_t n = write(stdin_fd_, data.data() + done, data.size() - done);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EPIPE) {
        block.raised();
        return Io::kClosed;
      }
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return Io::kClosed;
      const int ms = poll_ms_until(deadline);
      if (ms < 0) return Io::kTimeout;
      pollfd p{stdin_fd_, POLLOUT, 0};
      if (poll(&p, 1, ms) < 0 && errno != EINTR) {
        throw std::system_error(errno, std::generic_category(), "poll");
      }
    }
    return Io::kOk;
  }

  /// Reads one '\n'-terminated line (without the '\n', and without a '\r' before it) by
  /// `deadline`. On kClosed, kTimeout and kTooLong `line` is what was received of the line.
  Io read_line(std::string* line, Clock::time_point deadline, std::size_t max_bytes) {
    for (;;) {
      const std::size_t newline = buffer_.find('\n');
      if (newline != std::string::npos) {
        *line = buffer_.substr(0, newline);
        buffer_.erase(0, newline + 1);
        if (!line->empty() && line->back() == '\r') line->pop_back();
        return Io::kOk;
      }
      *line = buffer_;  // what there is of the line, should it end here
      if (buffer_.size() > max_bytes) return Io::kTooLong;
      const int ms = poll_ms_until(deadline);
      if (ms < 0) return Io::kTimeout;
      pollfd p{stdout_fd_, POLLIN, 0};
      const int ready = poll(&p, 1, ms);
      if (ready < 0 && errno != EINTR) throw std::system_error(errno, std::generic_category(), "poll");
      if (ready <= 0) continue;
      switch (read_available()) {
        case Read::kEof: return Io::kClosed;
        case Read::kData:
        case Read::kNothing: break;
      }
    }
  }

  /// Whatever the child printed since the last line read, without waiting (a well-behaved
  /// driver prints nothing between a response and the next request).
  std::string unsolicited_output() {
    if (stdout_fd_ >= 0) {
      while (read_available() == Read::kData) {
      }
    }
    return buffer_;
  }

  void close_stdin() { close_fd(&stdin_fd_); }

  /// Waits up to `timeout` for the child to exit, without reaping it (its pid, and so its
  /// process group id, stays ours until reap()). False if it is still running.
  bool wait_exit(Clock::duration timeout, siginfo_t* info) {
    if (pid_ <= 0) return true;
    const Clock::time_point deadline = Clock::now() + timeout;
    for (;;) {
      siginfo_t si;
      std::memset(&si, 0, sizeof si);
      const int r = waitid(P_PID, static_cast<id_t>(pid_), &si, WEXITED | WNOHANG | WNOWAIT);
      if (r == 0 && si.si_pid == pid_) {
        *info = si;
        return true;
      }
      if (r < 0 && errno == ECHILD) {
        // Reaped behind our back (SIGCHLD set to SIG_IGN): gone, status unknown.
        std::memset(info, 0, sizeof *info);
        pid_ = -1;
        return true;
      }
      const Clock::duration left = deadline - Clock::now();
      if (left <= Clock::duration::zero()) return false;
      std::this_thread::sleep_for(std::min<Clock::duration>(left, std::chrono::milliseconds(5)));
    }
  }

  /// Reaps a child that wait_exit() saw exit.
  void reap() {
    if (pid_ <= 0) return;
    while (waitpid(pid_, nullptr, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
  }

  /// SIGTERM to the child's process group, SIGKILL to it after `grace` (or at once to whatever
  /// of the group outlived a leader that exited), then reaps the child.
  void stop(Clock::duration grace) {
    if (pid_ <= 0) return;
    kill(-pid_, SIGTERM);
    siginfo_t info;
    wait_exit(grace, &info);
    if (pid_ <= 0) return;
    kill(-pid_, SIGKILL);  // the unreaped leader keeps the group id from being reused
    reap();
  }

 private:
  enum class Read { kData, kNothing, kEof };
  Read read_available() {
    char chunk[65536];
    const ssize_t n = read(stdout_fd_, chunk, sizeof chunk);
    if (n > 0) {
      buffer_.append(chunk, static_cast<std::size_t>(n));
      return Read::kData;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return Read::kNothing;
    return Read::kEof;  // end of file, or a read error: either way nothing more will come
  }

  pid_t pid_ = -1;
  int stdin_fd_ = -1;   // our end of the child's stdin
  int stdout_fd_ = -1;  // our end of the child's stdout
  std::string buffer_;  // received, not yet returned as a line
};

// ---------------------------------------------------------------------------------------------

ExternalExecutor::ExternalExecutor(std::string command, const ScannerConfig& scanner,
                                   ExternalExecutorConfig config)
    : command_(std::move(command)), scanner_(scanner), config_(config) {
  if (command_.empty()) throw std::invalid_argument("ExternalExecutor: the command is empty");
  if (!(std::isfinite(config_.timeout_s) && config_.timeout_s > 0) ||
      !(std::isfinite(config_.shutdown_timeout_s) && config_.shutdown_timeout_s > 0)) {
    throw std::invalid_argument("ExternalExecutor: timeouts must be finite and positive");
  }
  try {
    process_ = std::make_unique<DriverProcess>(command_);
  } catch (const std::system_error& e) {
    throw ExecutorError(ExecutorError::Reason::kSpawn, label() + " could not be started: " + e.what());
  }
  try {
    const json response = call("hello", {{"op", "hello"}, {"protocol", kExecutorProtocolVersion}});
    reported_rad_ = joints_from(response, "hello");
    timed_moves_ = response.value("timed_moves", false);
    relocates_ = response.value("relocates", false);
  } catch (...) {
    shutdown();
    throw;
  }
}

ExternalExecutor::~ExternalExecutor() {
  shutdown();
  process_.reset();
}

std::string ExternalExecutor::label() const { return "external executor '" + command_ + "'"; }

void ExternalExecutor::shutdown() noexcept {
  if (!process_ || !process_->running()) return;
  try {
    const Clock::duration grace = to_duration(config_.shutdown_timeout_s);
    const Clock::time_point deadline =
        Clock::now() + to_duration(std::min(config_.timeout_s, config_.shutdown_timeout_s));
    if (process_->write_all(json{{"op", "bye"}}.dump() + "\n", deadline) == DriverProcess::Io::kOk) {
      std::string ignored;
      process_->read_line(&ignored, deadline, config_.max_line_bytes);
    }
    process_->close_stdin();
    siginfo_t info;
    if (process_->wait_exit(grace, &info)) {
      process_->reap();
    } else {
      process_->stop(grace);
    }
  } catch (...) {
    // Best effort: ~DriverProcess still stops and reaps the child.
  }
}

json ExternalExecutor::call(const std::string& op, const json& request) {
  if (!process_ || !process_->running()) {
    throw ExecutorError(ExecutorError::Reason::kStopped,
                        label() + " was stopped after an earlier failure; cannot send '" + op + "'");
  }
  last_line_.clear();
  if (const std::string extra = process_->unsolicited_output(); !extra.empty()) {
    process_->stop(to_duration(config_.shutdown_timeout_s));
    throw ExecutorError(ExecutorError::Reason::kMalformed,
                        label() + ": printed output that answers no request before '" + op +
                            "': " + excerpt(extra));
  }
  const Clock::time_point deadline = Clock::now() + to_duration(timeout_of(op));
  switch (process_->write_all(request.dump() + "\n", deadline)) {
    case DriverProcess::Io::kOk: break;
    case DriverProcess::Io::kClosed: fail_exited(op, "");
    case DriverProcess::Io::kTimeout:
    case DriverProcess::Io::kTooLong: fail_timeout(op, "");
  }
  std::string line;
  switch (process_->read_line(&line, deadline, config_.max_line_bytes)) {
    case DriverProcess::Io::kOk: break;
    case DriverProcess::Io::kClosed: fail_exited(op, line);
    case DriverProcess::Io::kTimeout: fail_timeout(op, line);
    case DriverProcess::Io::kTooLong:
      last_line_ = line;
      fail_malformed(op, "the line is longer than " + std::to_string(config_.max_line_bytes) + " bytes");
  }
  last_line_ = line;

  ProtocolResponse response;
  try {
    response = parse_protocol_response(line, op);
  } catch (const InputError& e) {
    fail_malformed(op, e.what());
  }
  if (response.failure) {
    throw ExecutorError(ExecutorError::Reason::kDriverFailure,
                        label() + " failed '" + op + "': " + response.message["error"].get<std::string>());
  }
  return std::move(response.message);
}

void ExternalExecutor::fail_exited(const std::string& op, const std::string& partial_line) {
  const Clock::duration grace = to_duration(config_.shutdown_timeout_s);
  siginfo_t info;
  std::memset(&info, 0, sizeof info);
  const bool exited = process_->wait_exit(grace, &info);
  process_->stop(grace);
  std::string message = label() + (exited ? " exited (" + describe_exit(info) + ")" : " closed its standard output") +
                        " while waiting for the response to '" + op + "'";
  if (!partial_line.empty()) message += " (after an unterminated line: " + excerpt(partial_line) + ")";
  if (!exited) message += "; it was stopped";
  throw ExecutorError(ExecutorError::Reason::kExited, message);
}

void ExternalExecutor::fail_timeout(const std::string& op, const std::string& partial_line) {
  process_->stop(to_duration(config_.shutdown_timeout_s));
  std::string message = label() + " did not answer '" + op + "' within " +
                        format_seconds(timeout_of(op)) +
                        (op == "relocate" ? " s (ExternalExecutorConfig::relocate_timeout_s)"
                                          : " s (--executor-timeout-s)") +
                        "; it was stopped";
  if (!partial_line.empty()) message += " (it had sent an unterminated line: " + excerpt(partial_line) + ")";
  throw ExecutorError(ExecutorError::Reason::kTimeout, message);
}

void ExternalExecutor::fail_malformed(const std::string& op, const std::string& problem) {
  process_->stop(to_duration(config_.shutdown_timeout_s));
  throw ExecutorError(ExecutorError::Reason::kMalformed,
                      label() + ": malformed response to '" + op + "': " + problem +
                          "; the line was: " + excerpt(last_line_));
}

JointVector ExternalExecutor::joints_from(const json& response, const std::string& op) {
  try {
    return joints_from_response(response);
  } catch (const InputError& e) {
    fail_malformed(op, e.what());
  }
}

MotionResult ExternalExecutor::move(const JointTrajectory& trajectory) {
  const std::vector<JointVector>& path_rad = trajectory.waypoints_rad;
  MotionResult result;
  if (path_rad.empty()) {
    result.reported_rad = reported_rad_;
    return result;
  }
  json path_deg = json::array();
  for (std::size_t i = 0; i < path_rad.size(); ++i) {
    json q_deg = json::array();
    for (double q : path_rad[i]) {
      if (!std::isfinite(q)) {
        throw std::invalid_argument("ExternalExecutor::move: waypoint " + std::to_string(i) +
                                    " has a non-finite joint angle");
      }
      q_deg.push_back(rad_to_deg(q));
    }
    path_deg.push_back(std::move(q_deg));
  }
  json request = {{"op", "move"}, {"path_deg", std::move(path_deg)}};
  if (timed_moves_) {
    if (trajectory.times_s.size() != path_rad.size())
      throw std::invalid_argument("ExternalExecutor::move: times_s does not have one entry per waypoint");
    request["times_s"] = trajectory.times_s;
  }
  const json response = call("move", request);
  MoveResponse move;
  try {
    move = move_response_from_json(response);
  } catch (const InputError& e) {
    fail_malformed("move", e.what());
  }
  result.reported_rad = move.reported_rad;
  result.path_length_rad = move.path_length_rad;
  result.duration_s = move.duration_s.value_or(trajectory.times_s.empty() ? 0.0 : trajectory.times_s.back());
  if (!move.reached) {
    result.status = MotionResult::Status::kFailed;
    result.message = move.message;
    if (result.message.empty()) result.message = "the driver reports that the arm did not reach the path's end";
  }
  reported_rad_ = result.reported_rad;
  return result;
}

Scan ExternalExecutor::scan(int index) {
  if (index < 0) throw std::invalid_argument("ExternalExecutor::scan: negative index");
  const json response = call("scan", {{"op", "scan"}, {"index", index}});
  ScanResponse reply;
  try {
    reply = scan_response_from_json(response);
  } catch (const InputError& e) {
    fail_malformed("scan", e.what());
  }
  Scan scan;
  scan.index = index;
  scan.joint_rad = reply.joint_rad;
  scan.X_WS = reply.X_WS;
  scan.duration_s = reply.duration_s.value_or(scanner_.scan_time_s);
  // The PNG is read as a dataset's range image: same size check, same samples-to-metres rule.
  Dataset format;
  format.scanner = scanner_;
  format.range_scale_m = reply.range_scale_m;
  std::error_code ec;
  std::filesystem::path png = reply.png;
  if (const std::filesystem::path absolute = std::filesystem::absolute(png, ec); !ec) png = absolute;
  try {
    scan.image = read_range_image(png, format);
  } catch (const InputError& e) {
    fail_malformed("scan", std::string("/png: ") + e.what());
  }
  reported_rad_ = scan.joint_rad;
  return scan;
}

RelocationResult ExternalExecutor::relocate(const Pose& X_WB) {
  RelocationResult result;
  if (!relocates_) {
    // As Executor's default: a driver that did not offer it is never sent the request (it
    // would fail the unknown op, and so the run).
    result.reported_rad = reported_rad_;
    result.message = "the driver cannot move the arm's base (its hello did not say relocates)";
    return result;
  }
  if (!X_WB.matrix().allFinite())
    throw std::invalid_argument("ExternalExecutor::relocate: the base pose is not finite");
  const json response =
      call("relocate", {{"op", "relocate"}, {"base", pose_to_json_quat_wxyz(X_WB)}});
  RelocateResponse reply;
  try {
    reply = relocate_response_from_json(response);
  } catch (const InputError& e) {
    fail_malformed("relocate", e.what());
  }
  result.moved = reply.moved;
  result.X_WB = reply.X_WB;
  result.reported_rad = reply.reported_rad;
  result.duration_s = reply.duration_s.value_or(0.0);
  result.message = reply.message;
  if (!result.moved && result.message.empty())
    result.message = "the driver reports that the base was not moved";
  reported_rad_ = result.reported_rad;
  return result;
}

}  // namespace insitu
