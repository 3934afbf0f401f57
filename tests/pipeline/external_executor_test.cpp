// The external executor end to end: the real `insitu sim-driver` behind ExternalExecutor gives
// exactly what an in-process SimExecutor gives (up to the JSON text round trip of doubles and
// the 16-bit range encoding), and every way a driver can fail is an ExecutorError whose message
// names it, with no child process left behind, running or as a zombie.

#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/external_executor.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/dataset.h"
#include "schemas/error.h"
#include "kernels/ur_kinematics.h"
#include "schemas/png_io.h"
#include "schemas/pose_json.h"
#include "schemas/scene.h"
#include "tests/support/run_insitu.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using ::testing::ContainsRegex;
using ::testing::HasSubstr;

const fs::path kMugScene = fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json";
constexpr std::uint64_t kSeed = 3;

std::string shell_quote(const std::string& word) {
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// No child of the test process is left: waitpid(-1) knows of none, running or exited.
::testing::AssertionResult no_children() {
  errno = 0;
  const pid_t r = waitpid(-1, nullptr, WNOHANG);
  if (r == -1 && errno == ECHILD) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "waitpid(-1, WNOHANG) returned " << r
         << (r == 0 ? ": a child is still running" : ": a child had been left unreaped");
}

// A double as a driver sends it: printed with %.17g and read back (exact for IEEE doubles).
double through_text(double x) {
  char text[64];
  std::snprintf(text, sizeof text, "%.17g", x);
  return std::strtod(text, nullptr);
}

// A joint angle through the protocol: radians -> degrees on the wire -> radians.
double through_wire_deg(double q_rad) { return deg_to_rad(through_text(rad_to_deg(q_rad))); }

JointVector through_wire(const JointVector& q_rad) {
  JointVector out{};
  for (int j = 0; j < 6; ++j) out[j] = through_wire_deg(q_rad[j]);
  return out;
}

// The pose a scan response carries: xyz and the w >= 0 quaternion, through text.
Pose pose_through_wire(const Pose& X) {
  const std::array<double, 4> q = quat_wxyz(X);
  const Eigen::Vector3d xyz(through_text(X.translation().x()), through_text(X.translation().y()),
                            through_text(X.translation().z()));
  return pose_from_xyz_quat_wxyz(xyz, {through_text(q[0]), through_text(q[1]), through_text(q[2]),
                                       through_text(q[3])});
}

// Contract §5, written out independently of schemas/dataset.cpp.
float range_from_sample(std::uint16_t s, double range_scale_m) {
  if (s == 0) return RangeImage::kNoReturn;
  if (s == 65535) return RangeImage::kBeyondRange;
  return static_cast<float>(s * range_scale_m);
}

void expect_same_joints(const JointVector& actual, const JointVector& expected) {
  for (int j = 0; j < 6; ++j) EXPECT_EQ(actual[j], expected[j]) << "joint " << j;
}

void expect_same_scan(const Scan& external, const Scan& in_process) {
  EXPECT_EQ(external.index, in_process.index);
  expect_same_joints(external.joint_rad, through_wire(in_process.joint_rad));
  const Pose expected_X_WS = pose_through_wire(in_process.X_WS);
  EXPECT_TRUE(external.X_WS.matrix() == expected_X_WS.matrix())
      << "external\n" << external.X_WS.matrix() << "\nin process, through the wire\n" << expected_X_WS.matrix();
  ASSERT_EQ(external.image.width, in_process.image.width);
  ASSERT_EQ(external.image.height, in_process.image.height);
  ASSERT_EQ(external.image.range_m.size(), in_process.image.range_m.size());
  constexpr double kScale = 0.0001;
  int hits = 0, sample_mismatches = 0, range_mismatches = 0;
  for (std::size_t i = 0; i < in_process.image.range_m.size(); ++i) {
    const std::uint16_t s_in_process = range_to_sample(in_process.image.range_m[i], kScale);
    const std::uint16_t s_external = range_to_sample(external.image.range_m[i], kScale);
    sample_mismatches += s_in_process != s_external;
    const float expected = range_from_sample(s_in_process, kScale);
    const float actual = external.image.range_m[i];
    range_mismatches += !(actual == expected);
    hits += RangeImage::is_hit(actual);
  }
  EXPECT_EQ(sample_mismatches, 0);
  EXPECT_EQ(range_mismatches, 0);
  EXPECT_GT(hits, 100) << "the scan should see the mug and the table";
}

class ExternalExecutorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("insitu_extexec_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    scene_ = load_scene(kMugScene);
    ASSERT_TRUE(no_children()) << "the test process should start without children";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A /bin/sh driver script in the test's folder; returns the command that runs it.
  std::string driver(const std::string& name, const std::string& body) {
    const fs::path file = dir_ / name;
    std::ofstream(file) << "#!/bin/sh\n" << body;
    chmod(file.c_str(), 0755);
    return shell_quote(file.string());
  }

  ExternalExecutorConfig quick(double timeout_s = 5.0) const {
    ExternalExecutorConfig config;
    config.timeout_s = timeout_s;
    config.shutdown_timeout_s = 0.5;
    return config;
  }

  // The message of the ExecutorError that `f` throws, checking its reason.
  template <class F>
  std::string executor_error(ExecutorError::Reason reason, F&& f) {
    try {
      f();
    } catch (const ExecutorError& e) {
      EXPECT_EQ(static_cast<int>(e.reason()), static_cast<int>(reason)) << e.what();
      return e.what();
    }
    ADD_FAILURE() << "no ExecutorError was thrown";
    return "";
  }

  fs::path dir_;
  Scene scene_;
};

constexpr const char* kHelloAnswer =
    "read request\n"
    "echo '{\"ok\": true, \"protocol\": 1, \"joint_deg\": [0, -90, 90, -90, -90, 0]}'\n";

// A path from the current configuration to a nearby one, and the home as the arm reports it.
std::vector<JointVector> short_path(const JointVector& from_rad) {
  JointVector to = from_rad;
  to[0] += deg_to_rad(-8.0);
  to[1] += deg_to_rad(3.0);
  to[3] += deg_to_rad(5.0);
  to[5] += deg_to_rad(20.0);
  return {from_rad, to};
}

// `path` timed at the UR5e's limits at the default speed scale (the mug scene's arm).
JointTrajectory timed(const std::vector<JointVector>& path) {
  RobotConfig robot;
  robot_preset("ur5e", &robot);
  return time_path(path, robot.scaled_rate_limits());
}

TEST_F(ExternalExecutorTest, SimDriverMatchesTheInProcessSimulator) {
  const fs::path scan_dir = dir_ / "scans";
  {
    const std::string command = std::string(INSITU_BINARY) + " sim-driver " +
                                shell_quote(kMugScene.string()) + " --seed " + std::to_string(kSeed) +
                                " --scan-dir " + shell_quote(scan_dir.string());
    ExternalExecutor external(command, scene_.scanner, quick(60.0));
    SimExecutor in_process(scene_, kSeed);

    // hello: the reported start configuration; the mug scene has no robot.stations.
    expect_same_joints(external.reported_configuration(), through_wire(in_process.reported_configuration()));
    EXPECT_TRUE(external.timed_moves());
    EXPECT_FALSE(external.relocates());

    expect_same_scan(external.scan(0), in_process.scan(0));
    EXPECT_TRUE(fs::is_regular_file(scan_dir / "0000.png"));

    // The driver moves to the waypoints as they arrive through the wire; so does the reference.
    const std::vector<JointVector> path = short_path(external.reported_configuration());
    std::vector<JointVector> path_through_wire;
    for (const JointVector& q : path) path_through_wire.push_back(through_wire(q));
    const MotionResult moved = external.move(timed(path));
    const MotionResult reference = in_process.move(timed(path_through_wire));
    ASSERT_TRUE(reference) << reference.message;
    EXPECT_TRUE(moved) << moved.message;
    expect_same_joints(moved.reported_rad, through_wire(reference.reported_rad));
    EXPECT_EQ(moved.path_length_rad, reference.path_length_rad);
    EXPECT_GT(moved.path_length_rad, 0.0);
    // The driver's own duration (the simulator's, from where the arm truly is) comes through.
    EXPECT_EQ(moved.duration_s, reference.duration_s);
    EXPECT_NEAR(moved.duration_s, timed(path).times_s.back(), 0.01);
    expect_same_joints(external.reported_configuration(), moved.reported_rad);

    expect_same_scan(external.scan(1), in_process.scan(1));

    // A refused path: "reached": false with the simulator's own message, not an error.
    std::vector<JointVector> outside = {path.back(), path.back()};
    outside[1][2] = deg_to_rad(200.0);  // the elbow's limit is 180 deg
    std::vector<JointVector> outside_through_wire = {through_wire(outside[0]), through_wire(outside[1])};
    const MotionResult refused = external.move(timed(outside));
    const MotionResult refused_reference = in_process.move(timed(outside_through_wire));
    EXPECT_FALSE(refused);
    EXPECT_FALSE(refused_reference);
    EXPECT_EQ(refused.message, refused_reference.message);
    EXPECT_THAT(refused.message, HasSubstr("joint 3's limits"));
    expect_same_joints(refused.reported_rad, through_wire(refused_reference.reported_rad));

    // An empty path is answered without the driver: no motion.
    const MotionResult stay = external.move({});
    EXPECT_TRUE(stay);
    EXPECT_EQ(stay.path_length_rad, 0.0);
    expect_same_joints(stay.reported_rad, external.reported_configuration());
  }
  EXPECT_TRUE(no_children()) << "the destructor sends bye and reaps the driver";
}

TEST_F(ExternalExecutorTest, SimDriverWithoutScanDirCleansUpItsTemporaryFolder) {
  // The driver inherits TMPDIR: its temporary folder goes where the test can see it.
  const fs::path tmp = dir_ / "tmp";
  fs::create_directories(tmp);
  const char* old_tmpdir = std::getenv("TMPDIR");
  const std::string saved = old_tmpdir != nullptr ? old_tmpdir : "";
  setenv("TMPDIR", tmp.c_str(), 1);
  {
    const std::string command = std::string(INSITU_BINARY) + " sim-driver " + shell_quote(kMugScene.string());
    ExternalExecutor external(command, scene_.scanner, quick(60.0));
    const Scan scan = external.scan(0);
    EXPECT_EQ(scan.image.width, scene_.scanner.width);
    std::vector<fs::path> folders(fs::directory_iterator(tmp), fs::directory_iterator{});
    ASSERT_EQ(folders.size(), 1u);
    EXPECT_THAT(folders[0].filename().string(), HasSubstr("insitu-sim-driver-"));
    EXPECT_TRUE(fs::is_regular_file(folders[0] / "0000.png"));
  }
  if (old_tmpdir != nullptr) {
    setenv("TMPDIR", saved.c_str(), 1);
  } else {
    unsetenv("TMPDIR");
  }
  EXPECT_TRUE(fs::is_empty(tmp)) << "the driver removes the folder it created when it ends";
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, DriverThatExitsImmediately) {
  const std::string command = driver("exits.sh", "exit 3\n");
  const std::string message = executor_error(ExecutorError::Reason::kExited, [&] {
    ExternalExecutor external(command, scene_.scanner, quick());
  });
  EXPECT_THAT(message, ContainsRegex("^external executor '.*exits\\.sh'+ exited \\(status 3\\) while "
                                     "waiting for the response to 'hello'$"));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, CommandThatIsNotFound) {
  const std::string message = executor_error(ExecutorError::Reason::kExited, [&] {
    ExternalExecutor external(shell_quote((dir_ / "no-such-driver").string()), scene_.scanner, quick());
  });
  EXPECT_THAT(message, HasSubstr("exited (status 127) while waiting for the response to 'hello'"));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, DriverThatHangsIsStoppedAfterTheTimeout) {
  // The hanging part is a grandchild (sleep in the background): stopping the driver's process
  // group must stop it too.
  const fs::path sleeper_pid = dir_ / "sleeper.pid";
  const std::string command = driver(
      "hangs.sh", std::string(kHelloAnswer) + "read request\nsleep 30 &\necho $! > " +
                      shell_quote(sleeper_pid.string()) + "\nwait\n");
  ExternalExecutor external(command, scene_.scanner, quick(0.5));
  const std::string message = executor_error(ExecutorError::Reason::kTimeout, [&] {
    external.move(timed(short_path(external.reported_configuration())));
  });
  EXPECT_THAT(message, HasSubstr("did not answer 'move' within 0.5 s"));
  EXPECT_THAT(message, HasSubstr("hangs.sh"));
  EXPECT_TRUE(no_children());

  int pid = 0;
  std::ifstream(sleeper_pid) >> pid;
  ASSERT_GT(pid, 0);
  // Gone, or a zombie waiting for whoever adopted it: either way no longer running.
  auto running = [pid] {
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    if (!stat) return false;
    std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
    const std::size_t close = text.rfind(')');
    return close != std::string::npos && close + 2 < text.size() && text[close + 2] != 'Z' &&
           text.find("sleep") != std::string::npos;
  };
  for (int i = 0; i < 200 && running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_FALSE(running()) << "the driver's background sleep " << pid << " survived";

  // The executor is unusable afterwards, and says why.
  const std::string again = executor_error(ExecutorError::Reason::kStopped, [&] { external.scan(0); });
  EXPECT_THAT(again, HasSubstr("stopped after an earlier failure"));
}

// A driver written before timed moves: its hello says nothing of them, it fails any request
// with a key it does not know (as the protocol's "unknown keys are errors" asks of it), and its
// move response has no duration_s. It still works, and the motion counts its planned time.
TEST_F(ExternalExecutorTest, ADriverWithoutTimedMovesNeverSeesTheTimes) {
  const std::string move_answer =
      "read request\n"
      "case \"$request\" in *times_s*) echo '{\"ok\": false, \"error\": \"unknown key times_s\"}';;\n"
      "*) echo '{\"ok\": true, \"reached\": true, \"joint_deg\": [0, -90, 90, -90, -90, 0], "
      "\"path_length_rad\": 0.5}';; esac\n";
  const std::string command = driver("old.sh", std::string(kHelloAnswer) + move_answer + "sleep 30\n");
  ExternalExecutor external(command, scene_.scanner, quick());
  EXPECT_FALSE(external.timed_moves());
  const JointTrajectory trajectory = timed(short_path(external.reported_configuration()));
  const MotionResult moved = external.move(trajectory);
  EXPECT_TRUE(moved) << moved.message;
  ASSERT_EQ(trajectory.times_s.size(), 2u);
  EXPECT_GT(trajectory.times_s.back(), 0.0);
  EXPECT_EQ(moved.duration_s, trajectory.times_s.back());
}

// A driver that says timed_moves gets one time per waypoint, and its duration_s is the motion's.
TEST_F(ExternalExecutorTest, ADriverWithTimedMovesGetsTheTimesOfTheWaypoints) {
  const std::string hello =
      "read request\n"
      "echo '{\"ok\": true, \"protocol\": 1, \"joint_deg\": [0, -90, 90, -90, -90, 0], "
      "\"timed_moves\": true}'\n";
  const std::string move_answer =
      "read request\n"
      "case \"$request\" in *'\"times_s\":[0.0,'*) echo '{\"ok\": true, \"reached\": true, "
      "\"joint_deg\": [0, -90, 90, -90, -90, 0], \"path_length_rad\": 0.5, \"duration_s\": 2.5}';;\n"
      "*) echo '{\"ok\": false, \"error\": \"no times_s\"}';; esac\n";
  const std::string command = driver("timed.sh", hello + move_answer + "sleep 30\n");
  ExternalExecutor external(command, scene_.scanner, quick());
  EXPECT_TRUE(external.timed_moves());
  const MotionResult moved = external.move(timed(short_path(external.reported_configuration())));
  EXPECT_TRUE(moved) << moved.message;
  EXPECT_EQ(moved.duration_s, 2.5);
}

// A driver that logs every request line to `log` and answers hello with `hello_extra` added,
// then each further request (but bye) with the next of `answers`, then bye with {"ok": true}.
std::string logging_driver_body(const fs::path& log, const std::string& hello_extra,
                                const std::vector<std::string>& answers) {
  std::string body =
      "read -r request\necho \"$request\" >> " + shell_quote(log.string()) + "\n"
      "echo '{\"ok\": true, \"protocol\": 1, \"joint_deg\": [0, -90, 90, -90, -90, 0]" +
      hello_extra + "}'\n";
  for (const std::string& answer : answers) {
    body += "read -r request\necho \"$request\" >> " + shell_quote(log.string()) + "\n" +
            "echo '" + answer + "'\n";
  }
  body += "read -r request\necho \"$request\" >> " + shell_quote(log.string()) + "\n" +
          "echo '{\"ok\": true}'\n";
  return body;
}

std::vector<nlohmann::json> logged_requests(const fs::path& log) {
  std::vector<nlohmann::json> out;
  std::ifstream in(log);
  for (std::string line; std::getline(in, line);) out.push_back(nlohmann::json::parse(line));
  return out;
}

// A driver written before relocation: its hello says nothing of it, and it is never asked.
TEST_F(ExternalExecutorTest, ADriverWithoutRelocatesIsNeverAskedToMoveItsBase) {
  const fs::path log = dir_ / "requests.txt";
  {
    ExternalExecutor external(driver("old.sh", logging_driver_body(log, "", {})), scene_.scanner,
                              quick());
    EXPECT_FALSE(external.relocates());
    Pose X_WB = Pose::Identity();
    X_WB.translation() = Eigen::Vector3d(0.0, 0.3, 0.0);
    const RelocationResult stayed = external.relocate(X_WB);
    EXPECT_FALSE(stayed);
    EXPECT_EQ(stayed.message,
              "the driver cannot move the arm's base (its hello did not say relocates)");
    expect_same_joints(stayed.reported_rad, external.reported_configuration());
    EXPECT_EQ(stayed.duration_s, 0.0);
  }
  const std::vector<nlohmann::json> requests = logged_requests(log);
  ASSERT_EQ(requests.size(), 2u);
  EXPECT_EQ(requests[0]["op"], "hello");
  EXPECT_EQ(requests[1], nlohmann::json({{"op", "bye"}}));
  EXPECT_TRUE(no_children());
}

// A driver that says relocates gets one request per relocate() with the base pose exactly as
// insitu holds it (round-trip doubles), and its answer is the result.
TEST_F(ExternalExecutorTest, ADriverWithRelocatesGetsTheBasePoseAndItsAnswerIsTheResult) {
  const fs::path log = dir_ / "requests.txt";
  const std::string moved =
      "{\"ok\": true, \"moved\": true, \"base\": {\"xyz\": [0.02, 0.31, -0.001], "
      "\"quat_wxyz\": [0.9659258262890683, 0, 0, -0.25881904510252074]}, "
      "\"joint_deg\": [1, -91, 92, -93, -94, 5], \"duration_s\": 95.5}";
  const std::string refused =
      "{\"ok\": true, \"moved\": false, \"base\": {\"xyz\": [0.02, 0.31, -0.001], "
      "\"quat_wxyz\": [0.9659258262890683, 0, 0, -0.25881904510252074]}, "
      "\"joint_deg\": [1, -91, 92, -93, -94, 6]}";
  Pose X_WB = Pose::Identity();
  X_WB.linear() = Eigen::AngleAxisd(deg_to_rad(-30.0), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_WB.translation() = Eigen::Vector3d(0.1, 0.3, 0.0);
  RelocationResult first, second;
  {
    ExternalExecutor external(
        driver("relocates.sh", logging_driver_body(log, ", \"relocates\": true", {moved, refused})),
        scene_.scanner, quick());
    EXPECT_TRUE(external.relocates());
    EXPECT_FALSE(external.timed_moves());
    first = external.relocate(X_WB);
    expect_same_joints(external.reported_configuration(), first.reported_rad);
    second = external.relocate(X_WB);
    expect_same_joints(external.reported_configuration(), second.reported_rad);
  }
  const std::vector<nlohmann::json> requests = logged_requests(log);
  ASSERT_EQ(requests.size(), 4u) << "hello, one relocate per call, bye";
  for (int i : {1, 2}) {
    const nlohmann::json& request = requests[static_cast<std::size_t>(i)];
    EXPECT_NO_THROW(validate_protocol_message(request, "relocate_request", "request")) << request;
    EXPECT_EQ(request,
              nlohmann::json({{"op", "relocate"}, {"base", pose_to_json_quat_wxyz(X_WB)}}));
    const std::array<double, 4> q = quat_wxyz(X_WB);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(request["base"]["quat_wxyz"][k].get<double>(), q[k]);
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(request["base"]["xyz"][k].get<double>(), X_WB.translation()[k]);
  }
  EXPECT_EQ(requests[3], nlohmann::json({{"op", "bye"}}));

  EXPECT_TRUE(first) << first.message;
  EXPECT_EQ(first.message, "");
  const Pose X_WB_answered = pose_from_xyz_quat_wxyz(
      {0.02, 0.31, -0.001}, {0.9659258262890683, 0, 0, -0.25881904510252074});
  EXPECT_TRUE(first.X_WB.matrix() == X_WB_answered.matrix()) << first.X_WB.matrix();
  expect_same_joints(first.reported_rad, JointVector{deg_to_rad(1.0), deg_to_rad(-91.0),
                                                     deg_to_rad(92.0), deg_to_rad(-93.0),
                                                     deg_to_rad(-94.0), deg_to_rad(5.0)});
  EXPECT_EQ(first.duration_s, 95.5);
  // Not moved is an outcome, not an error; without a message or duration_s the result says so.
  EXPECT_FALSE(second);
  EXPECT_EQ(second.message, "the driver reports that the base was not moved");
  EXPECT_EQ(second.duration_s, 0.0);
  EXPECT_TRUE(second.X_WB.matrix() == X_WB_answered.matrix());
  EXPECT_EQ(second.reported_rad[5], deg_to_rad(6.0));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, AMalformedOrFailedRelocateResponseIsAnExecutorError) {
  const std::string hello =
      "read request\n"
      "echo '{\"ok\": true, \"protocol\": 1, \"joint_deg\": [0, -90, 90, -90, -90, 0], "
      "\"relocates\": true}'\n";
  auto relocate_answering = [&](const std::string& name, const std::string& answer,
                                ExecutorError::Reason reason) {
    const std::string command =
        driver(name, hello + "read request\necho '" + answer + "'\nsleep 30\n");
    ExternalExecutor external(command, scene_.scanner, quick());
    return executor_error(reason, [&] { external.relocate(Pose::Identity()); });
  };
  EXPECT_THAT(relocate_answering("no_base.sh",
                                 "{\"ok\": true, \"moved\": true, "
                                 "\"joint_deg\": [0, -90, 90, -90, -90, 0]}",
                                 ExecutorError::Reason::kMalformed),
              HasSubstr("malformed response to 'relocate': /base: missing required key \"base\""));
  EXPECT_TRUE(no_children());
  EXPECT_THAT(relocate_answering("not_unit.sh",
                                 "{\"ok\": true, \"moved\": true, \"base\": {\"xyz\": [0, 0, 0], "
                                 "\"quat_wxyz\": [2, 0, 0, 0]}, "
                                 "\"joint_deg\": [0, -90, 90, -90, -90, 0]}",
                                 ExecutorError::Reason::kMalformed),
              HasSubstr("malformed response to 'relocate': /base/quat_wxyz: quaternion norm is "
                        "2.000000, expected 1"));
  EXPECT_TRUE(no_children());
  EXPECT_THAT(relocate_answering("five_joints.sh",
                                 "{\"ok\": true, \"moved\": false, \"base\": {\"xyz\": [0, 0, 0], "
                                 "\"quat_wxyz\": [1, 0, 0, 0]}, "
                                 "\"joint_deg\": [0, -90, 90, -90, -90]}",
                                 ExecutorError::Reason::kMalformed),
              HasSubstr("malformed response to 'relocate': /joint_deg: expected exactly 6 items"));
  EXPECT_TRUE(no_children());
  EXPECT_THAT(relocate_answering("fails.sh", "{\"ok\": false, \"error\": \"cart brake stuck\"}",
                                 ExecutorError::Reason::kDriverFailure),
              ContainsRegex("failed 'relocate': cart brake stuck$"));
  EXPECT_TRUE(no_children());

  const std::string command = driver("fine.sh", hello + "sleep 30\n");
  ExternalExecutor external(command, scene_.scanner, quick());
  Pose nan_base = Pose::Identity();
  nan_base.translation().x() = std::nan("");
  EXPECT_THROW(external.relocate(nan_base), std::invalid_argument);
}

// The mug scene with one base station 0.3 m aside, turned towards the mug, written to `dir`
// (the mesh named by its absolute path, so that the scene may live anywhere).
fs::path mug_scene_with_a_station(const fs::path& dir) {
  nlohmann::json scene = nlohmann::json::parse(std::ifstream(kMugScene));
  nlohmann::json& mesh = scene["objects"][0]["mesh"];
  mesh["file"] =
      (kMugScene.parent_path() / mesh["file"].get<std::string>()).lexically_normal().string();
  scene["robot"]["stations"] = {
      {"bases", {{{"xyz", {0.0, 0.3, 0.0}}, {"rpy_deg", {0.0, 0.0, -30.0}}}}}};
  const fs::path file = dir / "mug_stations.json";
  std::ofstream(file) << scene.dump(2);
  return file;
}

// Through sim-driver a relocation is what the in-process simulator's is, and the scans after it
// report their scanner poses through the base the driver answered.
TEST_F(ExternalExecutorTest, SimDriverWithStationsRelocatesAndScansThroughTheNewBase) {
  const fs::path scene_file = mug_scene_with_a_station(dir_);
  const Scene scene = load_scene(scene_file);
  ASSERT_EQ(scene.robot.stations.X_WB.size(), 1u);
  const Pose& X_WB_station = scene.robot.stations.X_WB[0];
  {
    const std::string command = std::string(INSITU_BINARY) + " sim-driver " +
                                shell_quote(scene_file.string()) + " --seed " +
                                std::to_string(kSeed) + " --scan-dir " +
                                shell_quote((dir_ / "scans").string());
    ExternalExecutor external(command, scene.scanner, quick(60.0));
    SimExecutor in_process(scene, kSeed);
    EXPECT_TRUE(external.relocates());

    expect_same_scan(external.scan(0), in_process.scan(0));

    // The driver relocates to the pose as it arrives through the wire; so does the reference.
    const Pose X_WB_through_wire = pose_from_json_quat_wxyz(
        nlohmann::json::parse(pose_to_json_quat_wxyz(X_WB_station).dump()), "", "");
    const RelocationResult moved = external.relocate(X_WB_station);
    const RelocationResult reference = in_process.relocate(X_WB_through_wire);
    ASSERT_TRUE(reference) << reference.message;
    ASSERT_TRUE(moved) << moved.message;
    EXPECT_TRUE(moved.X_WB.matrix() == pose_through_wire(reference.X_WB).matrix())
        << moved.X_WB.matrix();
    EXPECT_TRUE(moved.X_WB.isApprox(X_WB_station, 1e-12));
    expect_same_joints(moved.reported_rad, through_wire(reference.reported_rad));
    expect_same_joints(external.reported_configuration(), moved.reported_rad);
    EXPECT_EQ(moved.duration_s, scene.robot.stations.relocation_time_s);
    EXPECT_FALSE(in_process.true_base().isApprox(in_process.reported_base(), 1e-9))
        << "the simulated cart lands off the station";

    const Scan after = external.scan(1);
    expect_same_scan(after, in_process.scan(1));
    // Through the answered base, not the scene's original one (0.3 m away).
    const Pose X_WS_through_base =
        moved.X_WB * forward_kinematics(scene.robot, after.joint_rad) * scene.scanner.X_FS;
    constexpr double kWireToleranceM = 1e-12;  // the pose's decimal round trips
    EXPECT_LT((after.X_WS.matrix() - X_WS_through_base.matrix()).cwiseAbs().maxCoeff(),
              kWireToleranceM);
    const Pose X_WS_original_base =
        scene.robot.X_WB * forward_kinematics(scene.robot, after.joint_rad) * scene.scanner.X_FS;
    EXPECT_GT((after.X_WS.translation() - X_WS_original_base.translation()).norm(), 0.1);
  }
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, DriverThatAnswersGarbage) {
  const std::string command =
      driver("garbage.sh", std::string(kHelloAnswer) + "read request\necho 'this is not JSON'\nsleep 30\n");
  ExternalExecutor external(command, scene_.scanner, quick());
  const std::string message = executor_error(ExecutorError::Reason::kMalformed, [&] {
    external.move(timed(short_path(external.reported_configuration())));
  });
  EXPECT_THAT(message, HasSubstr("malformed response to 'move': line 1, column 2: syntax error"));
  EXPECT_THAT(message, HasSubstr("the line was: \"this is not JSON\""));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, DriverWithASchemaViolation) {
  const std::string command = driver(
      "five_joints.sh",
      "read request\necho '{\"ok\": true, \"protocol\": 1, \"joint_deg\": [0, -90, 90, -90, -90]}'\nsleep 30\n");
  const std::string message = executor_error(ExecutorError::Reason::kMalformed, [&] {
    ExternalExecutor external(command, scene_.scanner, quick());
  });
  EXPECT_THAT(message, HasSubstr("malformed response to 'hello': /joint_deg: expected exactly 6 items, got 5"));
  EXPECT_THAT(message, HasSubstr("the line was: \"{\\\"ok\\\": true, \\\"protocol\\\": 1"));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, DriverWithAnUnknownKeyAndAWrongProtocol) {
  const std::string unknown = driver(
      "unknown_key.sh",
      "read request\necho '{\"ok\": true, \"protocol\": 1, \"joint_deg\": [0, 0, 0, 0, 0, 0], \"joints\": 1}'\n");
  EXPECT_THAT(executor_error(ExecutorError::Reason::kMalformed,
                             [&] { ExternalExecutor external(unknown, scene_.scanner, quick()); }),
              HasSubstr("/joints: unknown key \"joints\""));
  const std::string version = driver(
      "version.sh", "read request\necho '{\"ok\": true, \"protocol\": 2, \"joint_deg\": [0, 0, 0, 0, 0, 0]}'\n");
  EXPECT_THAT(executor_error(ExecutorError::Reason::kMalformed,
                             [&] { ExternalExecutor external(version, scene_.scanner, quick()); }),
              HasSubstr("/protocol: expected one of 1, got 2"));
  EXPECT_TRUE(no_children());
}

class PngDriverTest : public ExternalExecutorTest {
 protected:
  // A driver that answers hello, then one scan with `png`.
  std::string scan_driver(const fs::path& png) {
    const std::string answer = "{\"ok\": true, \"png\": \"" + png.string() +
                               "\", \"range_scale_m\": 0.0001, \"joint_deg\": [0, -90, 90, -90, -90, 0], "
                               "\"scanner_pose\": {\"xyz\": [0, 0, 1], \"quat_wxyz\": [1, 0, 0, 0]}}";
    return driver("png.sh", std::string(kHelloAnswer) + "read request\necho '" + answer + "'\nsleep 30\n");
  }
};

TEST_F(PngDriverTest, TruncatedPng) {
  Gray16Image image(scene_.scanner.width, scene_.scanner.height);
  for (std::size_t i = 0; i < image.value.size(); ++i) image.value[i] = static_cast<std::uint16_t>(i * 7919);
  const std::vector<std::uint8_t> bytes = encode_png_gray16(image);
  const fs::path png = dir_ / "truncated.png";
  std::ofstream(png, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                             static_cast<std::streamsize>(bytes.size() / 2));
  ExternalExecutor external(scan_driver(png), scene_.scanner, quick());
  const std::string message = executor_error(ExecutorError::Reason::kMalformed, [&] { external.scan(0); });
  EXPECT_THAT(message, HasSubstr("malformed response to 'scan': /png: " + png.string() + ": image_data"));
  EXPECT_TRUE(no_children());
}

TEST_F(PngDriverTest, PngOfTheWrongSize) {
  const fs::path png = dir_ / "small.png";
  write_png_gray16(png, Gray16Image(8, 8));
  ExternalExecutor external(scan_driver(png), scene_.scanner, quick());
  const std::string message = executor_error(ExecutorError::Reason::kMalformed, [&] { external.scan(0); });
  EXPECT_THAT(message, HasSubstr(png.string() + ": size"));
  EXPECT_TRUE(no_children());
}

TEST_F(PngDriverTest, MissingPng) {
  const fs::path png = dir_ / "nowhere.png";
  ExternalExecutor external(scan_driver(png), scene_.scanner, quick());
  const std::string message = executor_error(ExecutorError::Reason::kMalformed, [&] { external.scan(0); });
  EXPECT_THAT(message, HasSubstr(png.string() + ": cannot open"));
  EXPECT_TRUE(no_children());
}

TEST_F(PngDriverTest, ValidPngIsDecodedAsADatasetImage) {
  Gray16Image image(scene_.scanner.width, scene_.scanner.height);
  image.at(0, 0) = 0;
  image.at(0, 1) = 65535;
  image.at(0, 2) = 12345;
  const fs::path png = dir_ / "good.png";
  write_png_gray16(png, image);
  Scan scan;
  {
    ExternalExecutor external(scan_driver(png), scene_.scanner, quick());
    scan = external.scan(4);
    expect_same_joints(external.reported_configuration(), scan.joint_rad);
  }
  EXPECT_EQ(scan.index, 4);
  EXPECT_EQ(scan.image.at(0, 0), RangeImage::kNoReturn);
  EXPECT_EQ(scan.image.at(0, 1), RangeImage::kBeyondRange);
  EXPECT_EQ(scan.image.at(0, 2), static_cast<float>(12345 * 0.0001));
  EXPECT_DOUBLE_EQ(scan.joint_rad[1], deg_to_rad(-90.0));
  EXPECT_EQ(scan.X_WS.translation().z(), 1.0);
  EXPECT_TRUE(no_children()) << "a driver that ignores bye is stopped by the destructor";
}

TEST_F(ExternalExecutorTest, DriverFailureIsReportedAndTheDriverStillGetsBye) {
  const fs::path bye = dir_ / "bye.txt";
  const std::string command = driver(
      "fails.sh", std::string(kHelloAnswer) +
                      "read request\necho '{\"ok\": false, \"error\": \"brakes engaged\"}'\n"
                      "read request\necho \"$request\" > " + shell_quote(bye.string()) +
                      "\necho '{\"ok\": true}'\n");
  {
    ExternalExecutor external(command, scene_.scanner, quick());
    const std::string message = executor_error(ExecutorError::Reason::kDriverFailure, [&] {
      external.move(timed(short_path(external.reported_configuration())));
    });
    EXPECT_THAT(message, ContainsRegex("^external executor '.*fails\\.sh'+ failed 'move': brakes engaged$"));
  }
  std::string request;
  std::getline(std::ifstream(bye), request);
  EXPECT_EQ(nlohmann::json::parse(request), nlohmann::json({{"op", "bye"}}));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, WritingToADriverThatHasGoneDoesNotRaiseSigpipe) {
  // The driver exits without reading the move request; a path far larger than a pipe's buffer
  // makes the write itself fail (EPIPE), which would kill the test with SIGPIPE if unguarded.
  const std::string command = driver("leaves.sh", std::string(kHelloAnswer) + "exit 0\n");
  ExternalExecutor external(command, scene_.scanner, quick());
  std::vector<JointVector> path(5000, external.reported_configuration());
  const std::string message = executor_error(ExecutorError::Reason::kExited, [&] { external.move(timed(path)); });
  EXPECT_THAT(message, HasSubstr("exited (status 0) while waiting for the response to 'move'"));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, OutputThatAnswersNoRequest) {
  const std::string command =
      driver("chatty.sh", std::string(kHelloAnswer) + "echo 'debug: arm ready'\nsleep 30\n");
  ExternalExecutor external(command, scene_.scanner, quick());
  // Whether the extra line is seen before the request is written or read as its answer, it is
  // malformed output, quoted.
  const std::string message = executor_error(ExecutorError::Reason::kMalformed, [&] { external.scan(0); });
  EXPECT_THAT(message, HasSubstr("debug: arm ready"));
  EXPECT_TRUE(no_children());
}

TEST_F(ExternalExecutorTest, UnterminatedLineBeforeExit) {
  const std::string command = driver("partial.sh", "read request\nprintf '{\"ok\": tr'\nexit 4\n");
  const std::string message = executor_error(ExecutorError::Reason::kExited, [&] {
    ExternalExecutor external(command, scene_.scanner, quick());
  });
  EXPECT_THAT(message, HasSubstr("exited (status 4) while waiting for the response to 'hello' "
                                 "(after an unterminated line: \"{\\\"ok\\\": tr\")"));
  EXPECT_TRUE(no_children());
}

TEST(ExecutorProtocolSchema, AcceptsTheDocumentedMessagesAndRejectsOthers) {
  using nlohmann::json;
  EXPECT_NO_THROW(validate_protocol_message(json::parse(R"({"op": "hello", "protocol": 1})"), "hello_request", "m"));
  EXPECT_NO_THROW(validate_protocol_message(
      json::parse(R"({"op": "move", "path_deg": [[1, 2, 3, 4, 5, 6], [1, 2, 3, 4, 5, 7]]})"), "move_request", "m"));
  EXPECT_NO_THROW(validate_protocol_message(json::parse(R"({"op": "scan", "index": 0})"), "scan_request", "m"));
  EXPECT_NO_THROW(validate_protocol_message(json::parse(R"({"op": "bye"})"), "bye_request", "m"));
  EXPECT_NO_THROW(validate_protocol_message(
      json::parse(R"({"ok": true, "reached": false, "joint_deg": [1, 2, 3, 4, 5, 6], "path_length_rad": 0.5,
                      "message": "protective stop"})"),
      "move_response", "m"));
  EXPECT_NO_THROW(validate_protocol_message(
      json::parse(R"({"ok": true, "png": "a.png", "range_scale_m": 0.0001, "joint_deg": [1, 2, 3, 4, 5, 6],
                      "scanner_pose": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}})"),
      "scan_response", "m"));
  EXPECT_NO_THROW(validate_protocol_message(json::parse(R"({"ok": false, "error": "e"})"), "error_response", "m"));
  EXPECT_NO_THROW(validate_protocol_message(
      json::parse(
          R"({"ok": true, "protocol": 1, "joint_deg": [1, 2, 3, 4, 5, 6], "relocates": true})"),
      "hello_response", "m"));
  EXPECT_NO_THROW(validate_protocol_message(
      json::parse(R"({"op": "relocate", "base": {"xyz": [0, 0.3, 0], "quat_wxyz": [1, 0, 0, 0]}})"),
      "relocate_request", "m"));
  EXPECT_NO_THROW(validate_protocol_message(
      json::parse(R"({"ok": true, "moved": false,
                      "base": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]},
                      "joint_deg": [1, 2, 3, 4, 5, 6], "duration_s": 0, "message": "declined"})"),
      "relocate_response", "m"));

  auto violation = [](const char* text, const char* definition) -> std::string {
    try {
      validate_protocol_message(json::parse(text), definition, "m");
    } catch (const InputError& e) {
      return e.what();
    }
    return "accepted";
  };
  EXPECT_EQ(violation(R"({"op": "move", "path_deg": []})", "move_request"),
            "m: /path_deg: expected at least 1 item, got 0");
  EXPECT_EQ(violation(R"({"op": "scan", "index": -1})", "scan_request"), "m: /index: must be at least 0, got -1");
  EXPECT_EQ(violation(R"({"ok": true, "reached": true, "joint_deg": [1, 2, 3, 4, 5, 6]})", "move_response"),
            "m: /path_length_rad: missing required key \"path_length_rad\"");
  EXPECT_EQ(violation(R"({"ok": true, "png": "", "range_scale_m": 0.0001, "joint_deg": [1, 2, 3, 4, 5, 6],
                          "scanner_pose": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}})",
                      "scan_response"),
            "m: /png: must not be empty");
  EXPECT_EQ(violation(R"({"ok": true, "png": "a.png", "range_scale_m": 0, "joint_deg": [1, 2, 3, 4, 5, 6],
                          "scanner_pose": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}})",
                      "scan_response"),
            "m: /range_scale_m: must be greater than 0, got 0");
  EXPECT_EQ(violation(R"({"ok": "yes"})", "bye_response"), "m: /ok: expected boolean, got string \"yes\"");
  EXPECT_EQ(violation(R"({"op": "relocate", "base": {"xyz": [0, 0, 0]}})", "relocate_request"),
            "m: /base/quat_wxyz: missing required key \"quat_wxyz\"");
  EXPECT_EQ(violation(R"({"ok": true, "base": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]},
                          "joint_deg": [1, 2, 3, 4, 5, 6]})",
                      "relocate_response"),
            "m: /moved: missing required key \"moved\"");
  EXPECT_EQ(violation(R"({"ok": true, "moved": true,
                          "base": {"xyz": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]},
                          "joint_deg": [1, 2, 3, 4, 5, 6], "duration_s": -1})",
                      "relocate_response"),
            "m: /duration_s: must be at least 0, got -1");
  EXPECT_THROW(validate_protocol_message(json::object(), "fly_request", "m"), std::invalid_argument);
}

TEST(SimDriverCli, BadSceneIsExitTwoNamingTheFile) {
  const testing::Outcome outcome = testing::run_insitu("sim-driver /nonexistent/scene.json < /dev/null");
  EXPECT_EQ(outcome.status, 2) << outcome.output;
  EXPECT_THAT(outcome.output, HasSubstr("/nonexistent/scene.json"));
}

TEST_F(ExternalExecutorTest, SimDriverAnswersBadRequestsAndEndsAtBye) {
  const fs::path requests = dir_ / "requests.txt";
  std::ofstream(requests) << "{\"op\": \"scan\", \"index\": 0}\n{\"op\": \"hello\", \"protocol\": 1}\n"
                             "not json\n{\"op\": \"fly\"}\n{\"op\": \"move\", \"path_deg\": [[1, 2]]}\n"
                             "{\"op\": \"relocate\", \"base\": {\"xyz\": [0, 0, 0], "
                             "\"quat_wxyz\": [1, 0, 0, 0]}}\n"
                             "{\"op\": \"bye\"}\n{\"op\": \"hello\", \"protocol\": 1}\n";
  const testing::Outcome outcome = testing::run_insitu("sim-driver " + shell_quote(kMugScene.string()) + " < " +
                                                       shell_quote(requests.string()));
  EXPECT_EQ(outcome.status, 0) << outcome.output;
  std::istringstream lines(outcome.output);
  std::vector<nlohmann::json> responses;
  for (std::string line; std::getline(lines, line);) responses.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(responses.size(), 7u) << outcome.output << "(nothing is answered after bye)";
  EXPECT_EQ(responses[0]["ok"], false);
  EXPECT_THAT(responses[0]["error"].get<std::string>(), HasSubstr("the first request must be hello"));
  EXPECT_EQ(responses[1]["ok"], true);
  EXPECT_EQ(responses[1]["protocol"], 1);
  EXPECT_THAT(responses[2]["error"].get<std::string>(), HasSubstr("request: line 1, column 2: syntax error"));
  EXPECT_THAT(responses[3]["error"].get<std::string>(), HasSubstr("unknown op \"fly\""));
  EXPECT_THAT(responses[4]["error"].get<std::string>(), HasSubstr("/path_deg/0: expected exactly 6 items, got 2"));
  EXPECT_FALSE(responses[1].contains("relocates")) << "the mug scene has no robot.stations";
  EXPECT_EQ(responses[5]["ok"], false);
  EXPECT_THAT(responses[5]["error"].get<std::string>(),
              HasSubstr("relocate: the scene has no robot.stations"));
  EXPECT_EQ(responses[6], nlohmann::json({{"ok", true}}));
  EXPECT_TRUE(no_children());
}

}  // namespace
}  // namespace insitu
