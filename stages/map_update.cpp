#include "stages/map_update.h"

#include "stages/register.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <octomap/OcTree.h>

#include "kernels/self_filter.h"
#include "schemas/atomic_file.h"

namespace insitu {

bool MapUpdateConfig::is_valid(std::string* error) const {
  if (!(body_margin_m >= 0.0) || !std::isfinite(body_margin_m)) {
    if (error) *error = "body_margin_m: must be a finite number >= 0";
    return false;
  }
  if (occupied_policy != OccupiedPolicy::kLatestScanWins &&
      occupied_policy != OccupiedPolicy::kKeepOccupied) {
    if (error) *error = "occupied_policy: unknown value";
    return false;
  }
  return true;
}

MapUpdateStage::MapUpdateStage(const ScannerConfig& scanner, const RobotConfig& robot,
                               MapUpdateConfig config, Parallelism parallelism,
                               BufferKey<ScanRegistration> registration_buffer)
    : scanner_(scanner),
      robot_(robot),
      config_(config),
      parallelism_(parallelism),
      registration_buffer_(registration_buffer) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("MapUpdateConfig: " + error);
}

void MapUpdateStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(buffer::kScan);
  if (!registration_buffer_.empty() && buffers.get(registration_buffer_).refused()) return;
  // The body is where the arm reports itself; the rays start from the registered pose when
  // there is one.
  std::array<Capsule, kNumArmCapsules> capsules_W;
  std::span<const Capsule> body_W;
  if (config_.filter_robot_body) {
    arm_capsules(robot_, scanner_.X_FS, scan.joint_rad, capsules_W.data());
    body_W = capsules_W;
  }
  if (registration_buffer_.empty()) {
    update(scan, body_W, buffers.get(buffer::kMap));
    return;
  }
  const Pose& X_WS = buffers.get(registration_buffer_).X_WS;
  registered_.index = scan.index;
  registered_.joint_rad = scan.joint_rad;
  registered_.X_WS = X_WS;
  registered_.image = scan.image;  // the image buffer is reused from scan to scan
  update(registered_, body_W, buffers.get(buffer::kMap));
}

void MapUpdateStage::prepare_directions(int width, int height) {
  if (width == directions_width_ && height == directions_height_) return;
  // pixel_ray_S(row, col) = (sin a cos b, sin b, cos a cos b) with a from the column and b from
  // the row: two tables of sines and cosines instead of four trigonometric calls per pixel.
  sin_alpha_.resize(width);
  cos_alpha_.resize(width);
  sin_beta_.resize(height);
  cos_beta_.resize(height);
  for (int col = 0; col < width; ++col) {
    const double alpha = ((2.0 * col + 1.0) / width - 1.0) * scanner_.fov_rad / 2.0;
    sin_alpha_[col] = std::sin(alpha);
    cos_alpha_[col] = std::cos(alpha);
  }
  for (int row = 0; row < height; ++row) {
    const double beta = ((2.0 * row + 1.0) / height - 1.0) * scanner_.fov_rad / 2.0;
    sin_beta_[row] = std::sin(beta);
    cos_beta_[row] = std::cos(beta);
  }
  directions_width_ = width;
  directions_height_ = height;
}

void MapUpdateStage::update(const Scan& scan, std::span<const Capsule> body_W, VoxelGrid& map) {
  const RangeImage& image = scan.image;
  if (image.width < 0 || image.height < 0 ||
      image.range_m.size() != static_cast<std::size_t>(image.width) * image.height)
    throw std::invalid_argument("MapUpdateStage: range image of " +
                                std::to_string(image.range_m.size()) + " values is not " +
                                std::to_string(image.width) + " x " + std::to_string(image.height));
  prepare_directions(image.width, image.height);
  const std::size_t n = image.size();
  end_W_.resize(n);
  end_is_hit_.resize(n);

  // One ray per pixel, in image order; a no-return gets a NaN end point, which the kernels
  // ignore, so that rows can be converted in parallel without compacting.
  const Eigen::Matrix3d R_WS = scan.X_WS.linear();
  const Eigen::Vector3d origin_W = scan.X_WS.translation();
  const Eigen::Vector3d nan_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const std::size_t tasks = static_cast<std::size_t>(
      std::clamp(parallelism_.threads, 1, std::max(1, image.height)));
  task_stats_.assign(tasks, MapUpdateStats{});
  parallel_chunks(static_cast<std::size_t>(image.height), tasks, parallelism_,
                  [&](std::size_t task, std::size_t row_begin, std::size_t row_end) {
    MapUpdateStats& stats = task_stats_[task];
    for (std::size_t row = row_begin; row < row_end; ++row) {
      for (int col = 0; col < image.width; ++col) {
        const std::size_t i = row * static_cast<std::size_t>(image.width) + col;
        const float r = image.range_m[i];
        double length_m;
        if (r == RangeImage::kBeyondRange) {
          length_m = scanner_.max_range_m;
          ++stats.beyond_range;
        } else if (r > 0.0f && std::isfinite(r)) {
          length_m = r;
          ++stats.hits;
        } else {
          end_W_[i] = nan_W;
          end_is_hit_[i] = 0;
          ++stats.no_return;
          continue;
        }
        const Eigen::Vector3d d_S(sin_alpha_[col] * cos_beta_[row], sin_beta_[row],
                                  cos_alpha_[col] * cos_beta_[row]);
        end_W_[i] = origin_W + R_WS * (length_m * d_S);
        end_is_hit_[i] = r != RangeImage::kBeyondRange;
      }
    }
  });
  stats_ = {};
  for (const MapUpdateStats& s : task_stats_) {
    stats_.hits += s.hits;
    stats_.beyond_range += s.beyond_range;
    stats_.no_return += s.no_return;
  }
  stats_.body_hits = exclude_body_hits(n, end_W_.data(), body_W, config_.body_margin_m,
                                       parallelism_, end_is_hit_.data());
  stats_.hits -= stats_.body_hits;
  integrate_rays(n, origin_W, end_W_.data(), end_is_hit_.data(), config_.occupied_policy,
                 parallelism_, map);
}

namespace {

// OcTree with access to its root, so that the tree can be built top-down, already pruned,
// instead of one setNodeValue() per voxel (millions of root-to-leaf descents and a tree many
// times larger than the result until prune()).
class GridOcTree : public octomap::OcTree {
 public:
  using octomap::OcTree::OcTree;
  octomap::OcTreeNode* make_root() {
    root = new octomap::OcTreeNode();
    tree_size = 1;
    size_changed = true;
    return root;
  }
};

constexpr std::uint8_t kMixed = 3;  // an octant holding more than one state
constexpr int kTreeDepth = 16;      // OctoMap's key width

// Summaries of the grid's octants at every level of the octree: level L holds, for each
// OctoMap cell of edge 2^L voxels that overlaps the grid, the state all its voxels share
// (voxels outside the grid count as unknown) or kMixed.
class OctantPyramid {
 public:
  OctantPyramid(const VoxelGrid& map, const Eigen::Vector3i& key0) : map_(map), key0_(key0) {
    levels_.resize(kTreeDepth + 1);
    for (int level = 1; level <= kTreeDepth; ++level) {
      Level& l = levels_[level];
      for (int a = 0; a < 3; ++a) {
        l.first[a] = key0[a] >> level;
        l.dims[a] = ((key0[a] + map.dims()[a] - 1) >> level) - l.first[a] + 1;
      }
      l.state.resize(static_cast<std::size_t>(l.dims.x()) * l.dims.y() * l.dims.z());
      for (int z = 0; z < l.dims.z(); ++z)
        for (int y = 0; y < l.dims.y(); ++y)
          for (int x = 0; x < l.dims.x(); ++x) {
            const Eigen::Vector3i cell = l.first + Eigen::Vector3i(x, y, z);
            std::uint8_t merged = 0;
            for (int child = 0; child < 8; ++child) {
              const std::uint8_t s = state(level - 1, child_cell(cell, child));
              if (child == 0) merged = s;
              else if (s != merged) merged = kMixed;
              if (merged == kMixed) break;
            }
            l.state[index(l, cell)] = merged;
          }
    }
  }

  // The state of the octant at `level` whose key coordinates (key >> level) are `cell`.
  std::uint8_t state(int level, const Eigen::Vector3i& cell) const {
    if (level == 0) return map_.state(cell - key0_);
    const Level& l = levels_[level];
    const Eigen::Vector3i c = cell - l.first;
    if ((c.array() < 0).any() || (c.array() >= l.dims.array()).any()) return VoxelGrid::kUnknown;
    return l.state[index(l, cell)];
  }

  // OctoMap's child numbering: bit 0 of the index is x, bit 1 y, bit 2 z.
  static Eigen::Vector3i child_cell(const Eigen::Vector3i& cell, int child) {
    return 2 * cell + Eigen::Vector3i(child & 1, (child >> 1) & 1, (child >> 2) & 1);
  }

 private:
  struct Level {
    Eigen::Vector3i first = Eigen::Vector3i::Zero();
    Eigen::Vector3i dims = Eigen::Vector3i::Zero();
    std::vector<std::uint8_t> state;
  };
  static std::size_t index(const Level& l, const Eigen::Vector3i& cell) {
    const Eigen::Vector3i c = cell - l.first;
    return static_cast<std::size_t>(c.x()) +
           static_cast<std::size_t>(l.dims.x()) * (c.y() + static_cast<std::size_t>(l.dims.y()) * c.z());
  }

  const VoxelGrid& map_;
  Eigen::Vector3i key0_;
  std::vector<Level> levels_;
};

void build_octants(GridOcTree& tree, const OctantPyramid& pyramid, octomap::OcTreeNode* node,
                   int level, const Eigen::Vector3i& cell, float free_log_odds,
                   float occupied_log_odds) {
  for (int child = 0; child < 8; ++child) {
    const Eigen::Vector3i child_cell = OctantPyramid::child_cell(cell, child);
    const std::uint8_t s = pyramid.state(level - 1, child_cell);
    if (s == VoxelGrid::kUnknown) continue;
    octomap::OcTreeNode* c = tree.createNodeChild(node, child);
    if (s == kMixed) {
      build_octants(tree, pyramid, c, level - 1, child_cell, free_log_odds, occupied_log_odds);
    } else {
      c->setLogOdds(s == VoxelGrid::kOccupied ? occupied_log_odds : free_log_odds);
    }
  }
}

}  // namespace

void write_octomap_bt(const VoxelGrid& map, const std::filesystem::path& file) {
  GridOcTree tree(map.resolution_m());
  // Voxel (i, j, k) goes to the OctoMap cell of its centre: key0 + (i, j, k).
  Eigen::Vector3i key0;
  for (int a = 0; a < 3; ++a) {
    const double centre = map.origin_W()[a] + 0.5 * map.resolution_m();
    const double key = std::floor(centre / map.resolution_m()) + 32768.0;
    if (!(key >= 0.0) || key + map.dims()[a] > 65536.0)
      throw std::runtime_error(file.string() + ": the map does not fit in OctoMap's key range");
    key0[a] = static_cast<int>(key);
  }
  if (map.size() > 0) {
    const OctantPyramid pyramid(map, key0);
    const std::uint8_t root_state = pyramid.state(kTreeDepth, Eigen::Vector3i::Zero());
    if (root_state != VoxelGrid::kUnknown) {
      octomap::OcTreeNode* root = tree.make_root();
      const float free_log_odds = tree.getClampingThresMinLog();
      const float occupied_log_odds = tree.getClampingThresMaxLog();
      if (root_state == kMixed)
        build_octants(tree, pyramid, root, kTreeDepth, Eigen::Vector3i::Zero(), free_log_odds,
                      occupied_log_odds);
      else
        root->setLogOdds(root_state == VoxelGrid::kOccupied ? occupied_log_odds : free_log_odds);
      tree.updateInnerOccupancy();
    }
  }
  write_file_atomically(file, [&](std::ostream& out) {
    if (!tree.writeBinary(out)) throw std::runtime_error(file.string() + ": OctoMap write failed");
  });
}

}  // namespace insitu
