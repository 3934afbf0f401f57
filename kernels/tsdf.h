#pragma once
/// @file
/// A truncated signed distance field over a box, in sparse blocks, fused from range images, and
/// the triangle surface of its zero level (issue 21, item 3): the fused surface averages every
/// scan that saw a part, where the model's points are each one scan's.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/triangle_mesh.h"

namespace insitu {

/// The defaults were chosen on the bundled mug, table and chair at 1 mm range noise (README,
/// "The fused surface"): a wider band lets the two sides of thin parts bleed into each other,
/// and finer voxels were no more accurate, at more than twice the time.
struct TsdfConfig {
  /// Edge of a voxel, metres. > 0.
  double voxel_m = 0.0015;
  /// Half-width of the band around a return that a scan updates, metres; a voxel farther than
  /// this behind the return (along the ray) is not updated by it. Walls thinner than about
  /// this come out too thin or not at all. >= 2 voxel_m.
  double truncation_m = 0.004;
  /// A return's weight is max(cos, min_cos) * (reference_range_m / range)^2, cos the cosine
  /// between its ray and the surface normal estimated from its 4-neighbours (min_cos where they
  /// do not give one): a grazing or far return counts less. min_cos in (0, 1], reference > 0.
  double min_cos = 0.2;
  double reference_range_m = 0.5;
  /// Only voxels whose accumulated weight is at least this take part in the surface: by
  /// default any one return up to about 2 m away, even at the grazing limit (min_cos), so the
  /// surface covers what the model's points do; a higher bound trades coverage for parts seen
  /// more than once. > 0.
  double min_weight = 0.01;

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// The fused surface: vertices on the zero level, counter-clockwise seen from the free side,
/// with unit normals (area-weighted over the triangles at each vertex) pointing there.
struct FusedSurface {
  TriangleMesh mesh;
  Eigen::Matrix3Xf normals;
};

/// The field over `bounds_W`, a grid of voxel_m cubes from bounds_W.min, stored in blocks of
/// kBlock^3 voxels allocated where a scan's returns lie (within truncation_m). Each voxel holds
/// the weighted mean of its values over the scans that updated it and their total weight; a value
/// is the signed distance to the tangent plane of the return its centre projects to (along the
/// ray where the return has no normal), over truncation_m, clamped to [-1, 1]: in front of the
/// surface positive, behind negative. A scan updates a voxel only if it lies less than
/// truncation_m behind that return along the ray.
///
/// Determinism: fuse() allocates new blocks in the order of their coordinates and updates each
/// voxel on one thread, in scan order; extract() meshes each block on its own and merges in block
/// order. The same scans in the same order give the same field and surface at any thread count.
class TsdfVolume {
 public:
  static constexpr int kBlock = 8;

  /// @throws std::invalid_argument if !config.is_valid() (the message names the field) or the
  ///         box is empty or more than 2^20 voxels along an axis.
  TsdfVolume(const Aabb& bounds_W, TsdfConfig config = {});

  /// Fuses one range image taken at scanner pose X_WS (scanner to world); `rays` is its ray model
  /// (the same width and height). A voxel is updated from the pixel nearest to its projection.
  /// @throws std::invalid_argument if the image's size is not the table's.
  void fuse(const RangeImage& image, const PixelRayTable& rays, const Pose& X_WS,
            Parallelism parallelism = {});

  /// The surface of the zero level: marching tetrahedra (each cube of 8 voxel centres split into
  /// the six tetrahedra of its main diagonal, which neighbouring cubes share faces with, so the
  /// surface has no cracks) over the tetrahedra whose four voxels all have min_weight and no edge
  /// from -1 to 1 (a crossing only known to lie somewhere in the band); a vertex is where the value
  /// along an edge crosses zero, linearly (within a thousandth of an edge of a voxel: at the
  /// voxel), its normal the field's gradient there.
  FusedSurface extract(Parallelism parallelism = {}) const;

  /// The value and weight of voxel v (grid coordinates); false if it was never updated.
  bool voxel(const Eigen::Vector3i& v, float* value, float* weight) const;
  /// Centre of voxel v, world frame.
  Eigen::Vector3d center_W(const Eigen::Vector3i& v) const {
    return bounds_.min + (v.cast<double>() + Eigen::Vector3d::Constant(0.5)) * config_.voxel_m;
  }
  std::size_t num_blocks() const { return block_coord_.size(); }
  const TsdfConfig& config() const { return config_; }
  const Eigen::Vector3i& dims() const { return dims_; }

 private:
  static constexpr int kBlockVoxels = kBlock * kBlock * kBlock;
  static std::uint64_t block_key(const Eigen::Vector3i& b) {
    return static_cast<std::uint64_t>(b.x()) | (static_cast<std::uint64_t>(b.y()) << 21) |
           (static_cast<std::uint64_t>(b.z()) << 42);
  }
  // Voxel l of a block (0 <= l < kBlock per axis) as its index in the block, x fastest, and back.
  static int local_index(const Eigen::Vector3i& l) {
    return (l.z() * kBlock + l.y()) * kBlock + l.x();
  }
  static Eigen::Vector3i local_voxel(int i) {
    return {i % kBlock, (i / kBlock) % kBlock, i / (kBlock * kBlock)};
  }
  std::int32_t find_block(const Eigen::Vector3i& b) const;
  // Value and weight of voxel v, or weight 0 if never updated or outside the grid.
  void lookup(const Eigen::Vector3i& v, float* value, float* weight) const;

  Aabb bounds_;
  TsdfConfig config_;
  Eigen::Vector3i dims_;  // voxels along each axis
  std::unordered_map<std::uint64_t, std::int32_t> block_of_;
  std::vector<Eigen::Vector3i> block_coord_;
  // Block b's kBlockVoxels values (x fastest), then its kBlockVoxels weights; in pages of
  // kPageBlocks blocks allocated uninitialised, so that growing never copies and a new block's
  // memory is first touched (zeroed) by the thread that updates it.
  static constexpr std::size_t kPageBlocks = 256;
  float* block_values(std::size_t b) {
    return pages_[b / kPageBlocks].get() + (b % kPageBlocks) * 2 * kBlockVoxels;
  }
  const float* block_values(std::size_t b) const {
    return pages_[b / kPageBlocks].get() + (b % kPageBlocks) * 2 * kBlockVoxels;
  }
  std::vector<std::unique_ptr<float[]>> pages_;
  // Scratch reused from scan to scan, per pixel: its weight (0: no return), its point and the
  // unit normal there (zero: none), scanner frame.
  std::vector<float> pixel_weight_;
  std::vector<Eigen::Vector3f> pixel_point_, pixel_normal_;
};

}  // namespace insitu
