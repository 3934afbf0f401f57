// MapUpdateStage against OctoMap's own ray insertion (octomap::OcTree::insertPointCloud) on
// analytic scans of a chair on a floor, the robot-body filter, and the workspace.bt export read
// back by octomap::OcTree::readBinary.

#include "stages/map_update.h"

#include <cmath>
#include <cstdio>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include "kernels/self_filter.h"
#include "stages/buffer_keys.h"
#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

constexpr double kResolution_m = 0.02;
// The paper's 2 cm map over a box whose min corner lies on OctoMap's lattice (multiples of the
// resolution), so that voxels and OctoMap cells coincide.
const Aabb kWorkspace{Eigen::Vector3d(-1.5, -1.5, -0.1), Eigen::Vector3d(1.5, 1.5, 2.0)};

ScannerConfig test_scanner(int size_px) {
  ScannerConfig scanner;
  scanner.width = size_px;
  scanner.height = size_px;
  return scanner;  // 45 deg, 3 m, as the contract's defaults
}

// A range image of `object` from X_WS: the exact range (float), kBeyondRange where no surface
// lies within max range, kNoReturn at grazing incidence (> 70 deg) and on every 29th pixel.
RangeImage analytic_image(const analytic::Object& object, const ScannerConfig& scanner,
                          const Pose& X_WS) {
  RangeImage image(scanner.width, scanner.height);
  for (int row = 0; row < scanner.height; ++row)
    for (int col = 0; col < scanner.width; ++col) {
      const Eigen::Vector3d d_W = X_WS.linear() * pixel_ray_S(scanner, row, col);
      const analytic::Hit hit = analytic::cast(object, X_WS.translation(), d_W);
      float& r = image.at(row, col);
      if (!(hit.t_m < scanner.max_range_m)) r = RangeImage::kBeyondRange;
      else if (-hit.normal_W.dot(d_W) < std::cos(scanner.breakdown_angle_rad)) r = RangeImage::kNoReturn;
      else if ((row * scanner.width + col) % 29 == 0) r = RangeImage::kNoReturn;
      else r = static_cast<float>(hit.t_m);
    }
  return image;
}

// OctoMap set so that one observation decides and the latest scan wins, which is the paper's
// rule (OccupiedPolicy::kLatestScanWins): a hit adds logit(0.97) = +3.48, a miss -3.48, and the
// log-odds are clamped to +-logit(0.9) = +-2.20, so a single hit or miss flips any state.
void configure_latest_scan_wins(octomap::OcTree& tree) {
  tree.setProbHit(0.97);
  tree.setProbMiss(0.03);
  tree.setClampingThresMin(0.1);
  tree.setClampingThresMax(0.9);
  tree.setOccupancyThres(0.5);
}

// Feeds OctoMap the same rays: returns as end points, beyond-range rays as points beyond
// max range (OctoMap then frees them up to max range), no-returns left out.
void insert_into_octomap(const RangeImage& image, const ScannerConfig& scanner, const Pose& X_WS,
                         octomap::OcTree& tree) {
  octomap::Pointcloud cloud;
  for (int row = 0; row < image.height; ++row)
    for (int col = 0; col < image.width; ++col) {
      const float r = image.at(row, col);
      if (r == RangeImage::kNoReturn) continue;
      const double range_m = r == RangeImage::kBeyondRange ? 2.0 * scanner.max_range_m : r;
      const Eigen::Vector3d p = X_WS * (range_m * pixel_ray_S(scanner, row, col));
      cloud.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
    }
  const Eigen::Vector3d o = X_WS.translation();
  tree.insertPointCloud(cloud, octomap::point3d(o.x(), o.y(), o.z()), scanner.max_range_m);
}

std::uint8_t octomap_state(const octomap::OcTree& tree, const Eigen::Vector3d& p_W) {
  const octomap::OcTreeNode* node = tree.search(p_W.x(), p_W.y(), p_W.z());
  if (!node) return VoxelGrid::kUnknown;
  return tree.isNodeOccupied(node) ? VoxelGrid::kOccupied : VoxelGrid::kFree;
}

struct Agreement {
  std::size_t voxels = 0, agree = 0;
  std::size_t free = 0, occupied = 0;  // in the OctoMap tree, within the grid
  double fraction() const { return static_cast<double>(agree) / static_cast<double>(voxels); }
};

Agreement compare(const VoxelGrid& grid, const octomap::OcTree& tree) {
  Agreement a;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const std::uint8_t expected = octomap_state(tree, grid.center_W(grid.voxel_of_index(i)));
    ++a.voxels;
    a.agree += expected == grid.states()[i];
    a.free += expected == VoxelGrid::kFree;
    a.occupied += expected == VoxelGrid::kOccupied;
  }
  return a;
}

const std::vector<Pose>& scanner_poses() {
  static const std::vector<Pose> poses = {
      analytic::look_at({1.1, 0.3, 1.0}, {0.0, 0.0, 0.45}),
      analytic::look_at({-0.4, 1.2, 0.8}, {0.0, 0.0, 0.4}),
      analytic::look_at({0.5, -0.9, 0.3}, {0.0, 0.1, 0.5}),   // low: sees under the seat
      analytic::look_at({-1.0, -0.6, 1.6}, {0.1, 0.0, 0.3}),  // origin well inside, far floor
  };
  return poses;
}

RobotConfig test_robot() {
  RobotConfig robot;
  EXPECT_TRUE(robot_preset("ur10e", &robot));
  return robot;
}

TEST(MapUpdate, AgreesWithOctomapRayInsertionAfterOneAndSeveralScans) {
  const ScannerConfig scanner = test_scanner(256);
  const analytic::Object chair = analytic::chair_object();
  MapUpdateStage stage(scanner, test_robot(), MapUpdateConfig{}, Parallelism{2});
  VoxelGrid grid(kWorkspace, kResolution_m);
  octomap::OcTree tree(kResolution_m);
  configure_latest_scan_wins(tree);

  std::size_t occupied_then_freed = 0;  // by a later scan: where the rule across scans shows
  for (std::size_t s = 0; s < scanner_poses().size(); ++s) {
    const VoxelGrid before = grid;
    Scan scan;
    scan.index = static_cast<int>(s);
    scan.X_WS = scanner_poses()[s];
    scan.image = analytic_image(chair, scanner, scan.X_WS);
    stage.update(scan, {}, grid);
    insert_into_octomap(scan.image, scanner, scan.X_WS, tree);
    for (std::size_t i = 0; i < grid.size(); ++i)
      occupied_then_freed += before.states()[i] == VoxelGrid::kOccupied &&
                             grid.states()[i] == VoxelGrid::kFree;
    EXPECT_GT(stage.last_stats().hits, 10000u);
    EXPECT_GT(stage.last_stats().no_return, 1000u);
    if (s == 0 || s == 3) {
      EXPECT_GT(stage.last_stats().beyond_range, 1000u) << "scan " << s;
    }

    const Agreement a = compare(grid, tree);
    std::printf("after scan %zu: %zu hits, %zu beyond range, %zu no-return; OctoMap %zu free, "
                "%zu occupied; %zu of %zu voxels differ (agreement %.5f)\n",
                s, stage.last_stats().hits, stage.last_stats().beyond_range,
                stage.last_stats().no_return, a.free, a.occupied, a.voxels - a.agree, a.voxels,
                a.fraction());
    // Meaningful only if the scans decided a good part of the map.
    EXPECT_GT(a.free, 50000u) << "scan " << s;
    EXPECT_GT(a.occupied, 1500u) << "scan " << s;
    EXPECT_GE(a.fraction(), 0.999) << "after scan " << s << ": " << a.voxels - a.agree
                                   << " of " << a.voxels << " voxels differ";
  }
  std::printf("voxels occupied by one scan and freed by a later one: %zu\n", occupied_then_freed);
  EXPECT_GT(occupied_then_freed, 100u);
}

TEST(MapUpdate, BeyondRangeFreesUpToMaxRangeAndNoReturnChangesNothing) {
  ScannerConfig scanner = test_scanner(16);
  scanner.max_range_m = 1.0;
  MapUpdateStage stage(scanner, test_robot());
  VoxelGrid grid(kWorkspace, kResolution_m);
  // Earlier states everywhere, so that "changes nothing" is visible.
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<int> state(0, 2);
  for (auto& s : grid.mutable_states()) s = static_cast<std::uint8_t>(state(rng));
  const VoxelGrid before = grid;

  Scan scan;
  scan.X_WS = analytic::look_at({0.0, 0.0, 1.0}, {1.0, 0.0, 1.0});  // looking along +x
  scan.image = RangeImage(16, 16);  // all kNoReturn
  stage.update(scan, {}, grid);
  EXPECT_TRUE(std::equal(grid.states().begin(), grid.states().end(), before.states().begin()));
  EXPECT_EQ(stage.last_stats().no_return, 256u);

  std::fill(scan.image.range_m.begin(), scan.image.range_m.end(), RangeImage::kBeyondRange);
  stage.update(scan, {}, grid);
  EXPECT_EQ(stage.last_stats().beyond_range, 256u);
  std::size_t newly_occupied = 0;
  for (std::size_t i = 0; i < grid.size(); ++i)
    newly_occupied += grid.states()[i] == VoxelGrid::kOccupied &&
                      before.states()[i] != VoxelGrid::kOccupied;
  EXPECT_EQ(newly_occupied, 0u);
  for (int row = 0; row < 16; ++row)
    for (int col = 0; col < 16; ++col) {
      const Eigen::Vector3d d_W = scan.X_WS.linear() * pixel_ray_S(scanner, row, col);
      for (double t : {0.1, 0.5, 0.9})  // passed: free
        EXPECT_EQ(grid.state_at(scan.X_WS.translation() + t * d_W), VoxelGrid::kFree);
    }
  // Nothing past max range changed: along the axis, beyond 1 m + a voxel diagonal.
  for (double x = 1.04; x < 1.45; x += 0.02) {
    const Eigen::Vector3d p(x, 0.0, 1.0);
    EXPECT_EQ(grid.state_at(p), before.state_at(p)) << "x = " << x;
  }
  // The voxels behind the scanner are as they were.
  const Eigen::Vector3d behind(-0.3, 0.0, 1.0);
  EXPECT_EQ(grid.state_at(behind), before.state_at(behind));
}

TEST(MapUpdate, TheRobotNeverSeesItselfAsAnObstacle) {
  const ScannerConfig scanner = test_scanner(128);
  analytic::Object world;
  analytic::Box floor;
  floor.X_WB.translation() = Eigen::Vector3d(0, 0, -0.01);
  floor.half_m = Eigen::Vector3d(1.5, 1.5, 0.01);
  world.boxes.push_back(floor);
  // A link of the arm lying across the view, as a cylinder of the capsule's radius.
  const Capsule link{Eigen::Vector3d(0.2, -0.4, 0.15), Eigen::Vector3d(0.2, 0.4, 0.15), 0.06};
  analytic::Cylinder body;
  body.base_W = link.a_W;
  body.axis_W = (link.b_W - link.a_W).normalized();
  body.radius_m = link.radius_m;
  body.height_m = (link.b_W - link.a_W).norm();
  world.cylinders.push_back(body);

  Scan scan;
  scan.X_WS = analytic::look_at({0.0, 0.0, 1.0}, {0.3, 0.0, 0.0});
  scan.image = analytic_image(world, scanner, scan.X_WS);
  const MapUpdateConfig config;
  MapUpdateStage stage(scanner, test_robot(), config);

  VoxelGrid without_filter(kWorkspace, kResolution_m);
  stage.update(scan, {}, without_filter);
  EXPECT_EQ(stage.last_stats().body_hits, 0u);
  VoxelGrid grid(kWorkspace, kResolution_m);
  const std::vector<Capsule> body_W = {link};
  stage.update(scan, body_W, grid);
  EXPECT_GT(stage.last_stats().body_hits, 500u);

  // Where an occupied voxel's return lay, it was at least radius + margin from the axis; its
  // centre is within half a voxel diagonal of that return.
  const double min_distance_m = link.radius_m + config.body_margin_m - 0.5 * std::sqrt(3.0) * kResolution_m;
  std::size_t near_body_unfiltered = 0;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const Eigen::Vector3d c = grid.center_W(grid.voxel_of_index(i));
    const bool near_body = distance_to_capsule_axis(link, c) < min_distance_m;
    if (near_body && without_filter.states()[i] == VoxelGrid::kOccupied) ++near_body_unfiltered;
    if (near_body) {
      EXPECT_NE(grid.states()[i], VoxelGrid::kOccupied);
    }
  }
  EXPECT_GT(near_body_unfiltered, 100u);  // the body would have been an obstacle
  // The rays to the body still free the space in front of it.
  const Eigen::Vector3d o = scan.X_WS.translation();
  EXPECT_EQ(grid.state_at(o + 0.8 * (0.5 * (link.a_W + link.b_W) - o)), VoxelGrid::kFree);
  // The floor away from the body is still mapped.
  std::size_t floor_voxels = 0;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const Eigen::Vector3d c = grid.center_W(grid.voxel_of_index(i));
    floor_voxels += grid.states()[i] == VoxelGrid::kOccupied && std::abs(c.z()) < 0.02 &&
                    distance_to_capsule_axis(link, c) > 0.2;
  }
  EXPECT_GT(floor_voxels, 300u);
}

TEST(MapUpdate, RunReadsTheScanAndWritesTheMap) {
  const ScannerConfig scanner = test_scanner(64);
  const RobotConfig robot = test_robot();
  MapUpdateStage stage(scanner, robot);
  EXPECT_EQ(stage.name(), "map_update");
  EXPECT_EQ(stage.reads(), buffer_names(buffer::kScan));
  EXPECT_EQ(stage.writes(), buffer_names(buffer::kMap));
  BufferStore buffers;
  Scan& scan = buffers.emplace(buffer::kScan);
  scan.X_WS = analytic::look_at({0.8, 0.0, 1.0}, {0.0, 0.0, 0.4});
  scan.joint_rad = robot.home_rad;
  scan.image = analytic_image(analytic::chair_object(), scanner, scan.X_WS);
  VoxelGrid& map = buffers.emplace(buffer::kMap, kWorkspace, kResolution_m);
  stage.run(buffers);
  EXPECT_GT(map.count(VoxelGrid::kFree), 10000u);
  EXPECT_GT(map.count(VoxelGrid::kOccupied), 500u);
}

TEST(MapUpdate, SameMapAtAnyThreadCount) {
  const ScannerConfig scanner = test_scanner(128);
  const analytic::Object chair = analytic::chair_object();
  std::vector<VoxelGrid> maps;
  for (int threads : {1, 2, 5}) {
    MapUpdateStage stage(scanner, test_robot(), MapUpdateConfig{}, Parallelism{threads});
    VoxelGrid& grid = maps.emplace_back(kWorkspace, kResolution_m);
    const std::vector<Capsule> body = {{{0.3, 0.0, 0.4}, {0.3, 0.2, 0.6}, 0.05}};
    for (const Pose& X_WS : scanner_poses()) {
      Scan scan;
      scan.X_WS = X_WS;
      scan.image = analytic_image(chair, scanner, X_WS);
      stage.update(scan, body, grid);
    }
  }
  for (std::size_t m = 1; m < maps.size(); ++m)
    EXPECT_TRUE(std::equal(maps[m].states().begin(), maps[m].states().end(),
                           maps[0].states().begin()));
}

TEST(MapUpdate, ConfigValidation) {
  std::string error;
  EXPECT_TRUE(MapUpdateConfig{}.is_valid(&error));
  MapUpdateConfig bad;
  bad.body_margin_m = -0.01;
  EXPECT_FALSE(bad.is_valid(&error));
  EXPECT_NE(error.find("body_margin_m"), std::string::npos);
  EXPECT_THROW(MapUpdateStage(test_scanner(8), test_robot(), bad), std::invalid_argument);
  MapUpdateStage stage(test_scanner(8), test_robot());
  Scan scan;
  scan.image = RangeImage(8, 8);
  scan.image.range_m.pop_back();
  VoxelGrid grid(kWorkspace, kResolution_m);
  EXPECT_THROW(stage.update(scan, {}, grid), std::invalid_argument);
}

std::filesystem::path temp_file(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("insitu_map_update_test_" +
                                                             std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir / name;
}

// The .bt read back by OctoMap classifies every voxel of the grid as the grid does, and
// nothing outside it is known.
void expect_round_trip(const VoxelGrid& grid, const std::filesystem::path& file) {
  write_octomap_bt(grid, file);
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(file.string()));
  EXPECT_DOUBLE_EQ(tree.getResolution(), grid.resolution_m());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < grid.size(); ++i)
    differ += octomap_state(tree, grid.center_W(grid.voxel_of_index(i))) != grid.states()[i];
  EXPECT_EQ(differ, 0u);
  for (const Eigen::Vector3i& v : {Eigen::Vector3i(-1, 0, 0), Eigen::Vector3i(0, -1, 3),
                                  Eigen::Vector3i(grid.dims().x(), 2, 2),
                                  Eigen::Vector3i(4, grid.dims().y(), grid.dims().z())})
    EXPECT_EQ(octomap_state(tree, grid.center_W(v)), VoxelGrid::kUnknown);
  // Every leaf of the file lies inside the grid.
  const Aabb box = grid.box_W();
  for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it) {
    const double half = 0.5 * it.getSize();
    EXPECT_GE(it.getX() - half, box.min.x() - 1e-6);
    EXPECT_LE(it.getZ() + half, box.max.z() + 1e-6);
  }
}

TEST(WriteOctomapBt, RoundTripsAScannedMap) {
  const ScannerConfig scanner = test_scanner(128);
  MapUpdateStage stage(scanner, test_robot());
  VoxelGrid grid(kWorkspace, kResolution_m);
  for (const Pose& X_WS : scanner_poses()) {
    Scan scan;
    scan.X_WS = X_WS;
    scan.image = analytic_image(analytic::chair_object(), scanner, X_WS);
    stage.update(scan, {}, grid);
  }
  expect_round_trip(grid, temp_file("scanned.bt"));
  std::filesystem::remove_all(temp_file("").parent_path());
}

TEST(WriteOctomapBt, RoundTripsRandomStatesOffTheOctomapLattice) {
  std::mt19937_64 rng(11);
  // Origin not on a multiple of the resolution; odd dims; random states (mixed everywhere)
  // plus a uniform block, so both leaves and merged octants occur.
  VoxelGrid grid(Aabb{Eigen::Vector3d(0.013, -0.507, -0.031), Eigen::Vector3d(0.75, 0.0, 0.35)},
                 0.02);
  std::uniform_int_distribution<int> state(0, 2);
  for (auto& s : grid.mutable_states()) s = static_cast<std::uint8_t>(state(rng));
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i) grid.mutable_states()[grid.index(i + 3, j + 5, k)] = VoxelGrid::kFree;
  expect_round_trip(grid, temp_file("random.bt"));

  VoxelGrid unknown(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.05);
  expect_round_trip(unknown, temp_file("unknown.bt"));
  std::filesystem::remove_all(temp_file("").parent_path());
}

TEST(WriteOctomapBt, WritesOctomapsBinaryHeader) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.05);
  grid.fill(VoxelGrid::kFree);
  const std::filesystem::path file = temp_file("header.bt");
  write_octomap_bt(grid, file);
  std::ifstream in(file, std::ios::binary);
  std::string first_line;
  std::getline(in, first_line);
  EXPECT_EQ(first_line, "# Octomap OcTree binary file");  // what octovis and OctoMap look for
  std::filesystem::remove_all(file.parent_path());
}

TEST(WriteOctomapBt, FailureLeavesNoFile) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.05);
  const std::filesystem::path file = "/nonexistent_insitu_dir/workspace.bt";
  EXPECT_THROW(write_octomap_bt(grid, file), std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(file));
  // Beyond OctoMap's 16-bit keys: 32768 voxels of 5 cm = 1638 m from the world origin.
  const VoxelGrid far(Aabb{Eigen::Vector3d(2000, 0, 0), Eigen::Vector3d(2001, 1, 1)}, 0.05);
  const std::filesystem::path far_file = temp_file("far.bt");
  EXPECT_THROW(write_octomap_bt(far, far_file), std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(far_file));
  std::filesystem::remove_all(far_file.parent_path());
}

}  // namespace
}  // namespace insitu
