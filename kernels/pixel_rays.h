#pragma once
/// @file
/// The pixel rays of the range scanner (contract section 5) as a table, and their inverse.

#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace insitu {

/// The contract §5 pixel rays as a separable table (per column sin/cos alpha, per row sin/cos
/// beta), with one virtual pixel beyond each image edge (rows -1 and height, columns -1 and
/// width: the formula extended), and its inverse, the projection of a direction to continuous
/// pixel coordinates. Not a kernel: reset() allocates.
class PixelRayTable {
 public:
  PixelRayTable() = default;
  PixelRayTable(int width, int height, double fov_rad) { reset(width, height, fov_rad); }
  /// Recomputes the table (reusing its memory). Precondition: width, height > 0, 0 < fov < pi.
  void reset(int width, int height, double fov_rad);

  int width() const { return width_; }
  int height() const { return height_; }
  double fov_rad() const { return fov_rad_; }
  /// The largest angle between the rays of two 4-neighbours: fov / min(width, height)
  /// (vertical neighbours are exactly fov / height apart, horizontal ones at most fov / width).
  double neighbour_angle_rad() const { return fov_rad_ / (width_ < height_ ? width_ : height_); }

  /// Unit ray of pixel (row, col) in the scanner frame S; row in [-1, height], col in [-1, width].
  Eigen::Vector3f ray_S(int row, int col) const {
    const auto r = static_cast<std::size_t>(row + 1);
    const auto c = static_cast<std::size_t>(col + 1);
    return {sin_alpha_[c] * cos_beta_[r], sin_beta_[r], cos_alpha_[c] * cos_beta_[r]};
  }

  /// Continuous pixel coordinates of the ray through p_S (scanner frame, any distance): pixel
  /// (row, col)'s centre is at (row, col) exactly. Returns false if p_S.z() <= 0 (behind the
  /// scanner or at 90 degrees; never inside the field of view).
  bool project(const Eigen::Vector3f& p_S, float* row_f, float* col_f) const;

 private:
  int width_ = 0;
  int height_ = 0;
  double fov_rad_ = 0.0;
  std::vector<float> sin_alpha_, cos_alpha_;  // width + 2: columns -1 .. width
  std::vector<float> sin_beta_, cos_beta_;    // height + 2: rows -1 .. height
};

}  // namespace insitu
