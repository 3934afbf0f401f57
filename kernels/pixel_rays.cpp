#include "kernels/pixel_rays.h"

#include <algorithm>
#include <cmath>

namespace insitu {

void PixelRayTable::reset(int width, int height, double fov_rad) {
  width_ = width;
  height_ = height;
  fov_rad_ = fov_rad;
  sin_alpha_.resize(static_cast<std::size_t>(width) + 2);
  cos_alpha_.resize(static_cast<std::size_t>(width) + 2);
  sin_beta_.resize(static_cast<std::size_t>(height) + 2);
  cos_beta_.resize(static_cast<std::size_t>(height) + 2);
  for (int col = -1; col <= width; ++col) {
    const double alpha = ((2.0 * col + 1.0) / width - 1.0) * fov_rad / 2.0;
    sin_alpha_[static_cast<std::size_t>(col + 1)] = static_cast<float>(std::sin(alpha));
    cos_alpha_[static_cast<std::size_t>(col + 1)] = static_cast<float>(std::cos(alpha));
  }
  for (int row = -1; row <= height; ++row) {
    const double beta = ((2.0 * row + 1.0) / height - 1.0) * fov_rad / 2.0;
    sin_beta_[static_cast<std::size_t>(row + 1)] = static_cast<float>(std::sin(beta));
    cos_beta_[static_cast<std::size_t>(row + 1)] = static_cast<float>(std::cos(beta));
  }
}

bool PixelRayTable::project(const Eigen::Vector3f& p_S, float* row_f, float* col_f) const {
  if (!(p_S.z() > 0.0f)) return false;
  // Inverse of d = (sin a cos b, sin b, cos a cos b): tan a = d_x / d_z (cos b > 0), sin b = d_y.
  const float alpha = std::atan2(p_S.x(), p_S.z());
  const float beta = std::asin(std::clamp(p_S.y() / p_S.norm(), -1.0f, 1.0f));
  const auto half_fov = static_cast<float>(fov_rad_ / 2.0);
  *col_f = (alpha / half_fov + 1.0f) * static_cast<float>(width_) / 2.0f - 0.5f;
  *row_f = (beta / half_fov + 1.0f) * static_cast<float>(height_) / 2.0f - 0.5f;
  return true;
}

}  // namespace insitu
