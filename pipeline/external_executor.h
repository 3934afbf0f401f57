#pragma once
/// @file
/// ExternalExecutor: an Executor behind a driver program that speaks the line-delimited JSON
/// protocol of schemas/executor_protocol.schema.json (the schema's descriptions are the
/// protocol's reference). `insitu sim-driver` (pipeline/sim_driver.h) is the reference driver.
///
///   insitu -> driver                              driver -> insitu
///   {"op": "hello", "protocol": 1}                {"ok": true, "protocol": 1, "joint_deg": [6],
///                                                  ["timed_moves": true,] ["relocates": true]}
///   {"op": "move", "path_deg": [[6], ...],        {"ok": true, "reached": b, "joint_deg": [6],
///    ["times_s": [t, ...]]}                        "path_length_rad": x, ["duration_s": t,]
///                                                  "message": "..."}
///   {"op": "scan", "index": i}                    {"ok": true, "png": "path.png",
///                                                  "range_scale_m": s, "joint_deg": [6],
///                                                  "scanner_pose": {"xyz", "quat_wxyz"},
///                                                  ["duration_s": t]}
///   {"op": "relocate",                            {"ok": true, "moved": b,
///    "base": {"xyz", "quat_wxyz"}}                 "base": {"xyz", "quat_wxyz"},
///                                                  "joint_deg": [6], ["duration_s": t,]
///                                                  ["message": "..."]}
///   {"op": "bye"}                                 {"ok": true}, then the driver exits
///   any request                                   {"ok": false, "error": "..."}
///
/// The keys in brackets are optional. times_s goes only to a driver whose hello said
/// timed_moves, and relocate only to one whose hello said relocates, so a driver written before
/// them never sees either.

#include <algorithm>
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "pipeline/executor_protocol.h"
#include "schemas/scanner_config.h"
#include "stages/executor.h"

namespace insitu {

/// The protocol version this build speaks (the "protocol" of hello).
constexpr int kExecutorProtocolVersion = 1;

/// The external executor failed: the driver could not be started, exited, did not answer in
/// time, answered a line that is not a valid response, or reported a failure of its own. The
/// loop catches it, saves the model so far and exits with status 1. what() names the command
/// and the request, e.g.
///   external executor './arm.sh' exited (status 3) while waiting for the response to 'move'
///   external executor './arm.sh' did not answer 'scan' within 30 s (--executor-timeout-s); it was stopped
///   external executor './arm.sh': malformed response to 'hello': /joint_deg: expected exactly
///       6 items, got 5; the line was: "{\"ok\": true, ...}"
///   external executor './arm.sh' failed 'move': brakes engaged
class ExecutorError : public std::runtime_error {
 public:
  enum class Reason {
    kSpawn,          ///< /bin/sh could not be started
    kExited,         ///< the driver exited, or closed its stdout, before answering
    kTimeout,        ///< no complete response line within the timeout
    kMalformed,      ///< not JSON, a schema violation, a bad value or an unreadable PNG
    kDriverFailure,  ///< a well-formed {"ok": false, "error": ...} response
    kStopped,        ///< a request after an earlier failure stopped the driver
  };
  ExecutorError(Reason reason, const std::string& message)
      : std::runtime_error(message), reason_(reason) {}
  Reason reason() const { return reason_; }

 private:
  Reason reason_;
};

struct ExternalExecutorConfig {
  /// Per request: from the start of writing the request to the end of the response line.
  double timeout_s = 30.0;
  /// The same for relocate, which waits for an operator to push the cart and confirm: the
  /// larger of this and timeout_s.
  double relocate_timeout_s = 900.0;
  /// At shutdown: how long bye and the driver's exit may take; and after SIGTERM, how long
  /// before SIGKILL.
  double shutdown_timeout_s = 2.0;
  /// A longer response line is malformed (a driver printing binary garbage must not exhaust
  /// memory).
  std::size_t max_line_bytes = std::size_t{1} << 20;
};

class DriverProcess;  // the child and its pipes (external_executor.cpp)

/// Runs `command` with /bin/sh -c in a new process group (so that stopping it also stops what it
/// started; a terminal's Ctrl-C therefore reaches insitu only, and the driver sees its stdin
/// close when insitu goes), the child's stdin and stdout on pipes, its stderr shared with ours.
/// The constructor sends hello; reported_configuration() is then the hello's joint_deg, and after
/// each move, scan or relocate the joint_deg of its response.
///
/// Every response is parsed by parse_protocol_response() and the *_from_json() readers of
/// pipeline/executor_protocol.h: validated against the protocol schema, then semantically: finite numbers
/// (JSON has no NaN; an overflowing literal is rejected), near-unit quaternions, and the scan's
/// PNG (png is resolved against the current working directory when relative) a 16-bit
/// greyscale image of exactly `scanner`'s width x height, decoded with read_range_image() of
/// schemas/dataset.h (samples to metres exactly as a recorded dataset is read). Requests are
/// written with round-trip precision for doubles (nlohmann's shortest exact form, as %.17g).
///
/// Failures throw ExecutorError. Except for kDriverFailure (the driver is in step and keeps
/// running) the driver is stopped at once: SIGTERM to its group, SIGKILL after
/// shutdown_timeout_s, and reaped, so no zombie is left; further calls throw kStopped.
/// Writing to a driver that has gone never raises SIGPIPE in insitu (the signal is blocked on
/// the writing thread and a pending one discarded), it is reported as kExited.
///
/// Not thread-safe: one caller at a time (the loop's move and scan stages).
class ExternalExecutor final : public Executor {
 public:
  /// Starts the driver and says hello.
  /// @throws ExecutorError (kSpawn, kExited, kTimeout, kMalformed, kDriverFailure); the driver
  ///         is then stopped and reaped.
  /// @throws std::invalid_argument if `command` is empty or the config's times are not positive.
  ExternalExecutor(std::string command, const ScannerConfig& scanner,
                   ExternalExecutorConfig config = {});
  /// Best effort, within three times shutdown_timeout_s: sends bye and reads its answer, closes
  /// the driver's stdin, waits for its exit, stops it if it lingers, reaps it. Never throws.
  ~ExternalExecutor() override;

  ExternalExecutor(const ExternalExecutor&) = delete;
  ExternalExecutor& operator=(const ExternalExecutor&) = delete;

  /// The last configuration the driver reported (hello, move or scan); no request is sent.
  JointVector reported_configuration() override { return reported_rad_; }
  /// One move request. An empty path sends nothing and returns kReached at the last reported
  /// configuration with length 0. "reached": false -> MotionResult::Status::kFailed with the
  /// driver's message (or a generic one if it gave none).
  /// The motion's duration is the driver's duration_s, or else the trajectory's planned time.
  /// @throws std::invalid_argument for a non-finite joint angle in the trajectory;
  ///         ExecutorError as the constructor, and kStopped.
  MotionResult move(const JointTrajectory& trajectory) override;
  /// One scan request; the Scan carries the reported pose and joints, the image decoded from the
  /// driver's PNG, and the driver's duration_s or else the scanner's scan_time_s.
  /// @throws std::invalid_argument if index < 0; ExecutorError as move().
  Scan scan(int index) override;
  /// One relocate request with the base pose X_WB, when the driver's hello said relocates; the
  /// result carries the driver's moved, base (as X_WB), joint_deg and message, and its
  /// duration_s or else 0 (not known). "moved": false with no message gets a generic one. To a
  /// driver that did not say relocates nothing is sent: !moved at the last reported
  /// configuration, with a message saying the driver cannot move the arm's base.
  /// @throws std::invalid_argument for a non-finite X_WB; ExecutorError as move().
  RelocationResult relocate(const Pose& X_WB) override;

  const std::string& command() const { return command_; }
  /// Whether the driver's hello said timed_moves (it is sent each move's times_s).
  bool timed_moves() const { return timed_moves_; }
  /// Whether the driver's hello said relocates (it can move the arm's base; relocate() asks it).
  bool relocates() const { return relocates_; }

 private:
  std::string label() const;
  /// The timeout of request `op`, seconds (ExternalExecutorConfig).
  double timeout_of(const std::string& op) const {
    return op == "relocate" ? std::max(config_.timeout_s, config_.relocate_timeout_s)
                            : config_.timeout_s;
  }
  void shutdown() noexcept;
  /// Sends `request` and returns the validated "ok": true response; keeps its line in
  /// last_line_ for messages.
  nlohmann::json call(const std::string& op, const nlohmann::json& request);
  // Each stops and reaps the driver, then throws ExecutorError.
  [[noreturn]] void fail_exited(const std::string& op, const std::string& partial_line);
  [[noreturn]] void fail_timeout(const std::string& op, const std::string& partial_line);
  [[noreturn]] void fail_malformed(const std::string& op, const std::string& problem);
  JointVector joints_from(const nlohmann::json& response, const std::string& op);

  std::string command_;
  ScannerConfig scanner_;
  ExternalExecutorConfig config_;
  std::unique_ptr<DriverProcess> process_;
  JointVector reported_rad_{};
  bool timed_moves_ = false;
  bool relocates_ = false;
  std::string last_line_;  ///< the last response line read
};

}  // namespace insitu
