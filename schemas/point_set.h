#pragma once
/// @file
/// PointSet: a flat structure-of-arrays point cloud.

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace insitu {

/// Points with optional per-point columns. Each column is one contiguous buffer:
///  - xyz: 3 x N float, metres, in the frame the owner states (usually the world W);
///  - normals (optional): 3 x N float, unit vectors, same frame;
///  - scan_count (optional): N uint16, how many scans saw the point.
/// Every present column has size() entries; resize() resizes them all together, and any
/// reference or pointer into a column goes stale on resize().
class PointSet {
 public:
  PointSet() = default;
  explicit PointSet(std::size_t n, bool with_normals = false, bool with_counts = false) {
    if (with_normals) normals_.resize(3, 0);
    has_normals_ = with_normals;
    has_counts_ = with_counts;
    resize(n);
  }

  std::size_t size() const { return static_cast<std::size_t>(xyz_.cols()); }
  bool empty() const { return size() == 0; }
  bool has_normals() const { return has_normals_; }
  bool has_counts() const { return has_counts_; }

  void resize(std::size_t n) {
    xyz_.conservativeResize(3, static_cast<Eigen::Index>(n));
    if (has_normals_) normals_.conservativeResize(3, static_cast<Eigen::Index>(n));
    if (has_counts_) counts_.resize(n, 0);
  }
  void enable_normals() {
    if (!has_normals_) { normals_.setZero(3, xyz_.cols()); has_normals_ = true; }
  }
  void enable_counts() {
    if (!has_counts_) { counts_.assign(size(), 0); has_counts_ = true; }
  }

  const Eigen::Matrix3Xf& xyz() const { return xyz_; }
  Eigen::Matrix3Xf& mutable_xyz() { return xyz_; }
  /// Throws std::logic_error if the set has no normals.
  const Eigen::Matrix3Xf& normals() const { check(has_normals_, "normals"); return normals_; }
  Eigen::Matrix3Xf& mutable_normals() { check(has_normals_, "normals"); return normals_; }
  const std::vector<std::uint16_t>& scan_count() const { check(has_counts_, "scan_count"); return counts_; }
  std::vector<std::uint16_t>& mutable_scan_count() { check(has_counts_, "scan_count"); return counts_; }

 private:
  static void check(bool present, const char* column) {
    if (!present) throw std::logic_error(std::string("PointSet has no ") + column + " column");
  }
  Eigen::Matrix3Xf xyz_;
  Eigen::Matrix3Xf normals_;
  std::vector<std::uint16_t> counts_;
  bool has_normals_ = false;
  bool has_counts_ = false;
};

}  // namespace insitu
