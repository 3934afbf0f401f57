#include "schemas/view_tensor.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace insitu {

std::vector<double> default_sphere_radii_m(const Aabb& object_bbox, const ScannerConfig& scanner,
                                           int count) {
  if (count < 1) throw std::invalid_argument("default_sphere_radii_m: count must be >= 1");
  const double half_diagonal_m = 0.5 * object_bbox.size().norm();
  const double first_m = std::max(0.30, scanner.min_range_m + 0.10);
  // The nearest sphere that lies wholly beyond the box and its minimum range.
  const double outer_m = scanner.min_range_m + half_diagonal_m + 0.01;
  std::vector<double> radii_m(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k) {
    double r = first_m;
    if (count == 1) r = std::max(first_m, outer_m);
    if (k > 0) r = std::max(first_m + 0.10 * k, outer_m + 0.10 * (k - 1));
    radii_m[static_cast<std::size_t>(k)] = std::min(r, scanner.max_range_m);
  }
  return radii_m;
}

ViewSpace::ViewSpace(const Eigen::Vector3d& centre_W, std::vector<double> radii_m)
    : centre_W_(centre_W), radii_m_(std::move(radii_m)) {
  if (radii_m_.empty()) throw std::invalid_argument("ViewSpace: no sphere radii");
  if (!centre_W_.allFinite()) throw std::invalid_argument("ViewSpace: centre_W is not finite");
  for (double r : radii_m_)
    if (!(r > 0.0) || !std::isfinite(r))
      throw std::invalid_argument("ViewSpace: sphere radii must be finite and > 0, got " +
                                  std::to_string(r));
  positions_W_.resize(3, static_cast<Eigen::Index>(position_count()));
  for (int s = 0; s < sphere_count(); ++s)
    for (int ip = 0; ip < kViewBins; ++ip)
      for (int jp = 0; jp < kViewBins; ++jp) {
        const double th = theta_rad(ip), ph = phi_rad(jp);
        const Eigen::Vector3d unit(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph),
                                   std::cos(th));
        positions_W_.col(static_cast<Eigen::Index>(position_index(s, ip, jp))) =
            centre_W_ + radii_m_[static_cast<std::size_t>(s)] * unit;
      }
}

ViewSpace ViewSpace::for_object(const Aabb& object_bbox, const ScannerConfig& scanner,
                                int sphere_count) {
  return ViewSpace(object_bbox.center(),
                   default_sphere_radii_m(object_bbox, scanner, sphere_count));
}

const Eigen::Matrix3Xd& ViewSpace::axes_W() {
  static const Eigen::Matrix3Xd axes = [] {
    Eigen::Matrix3Xd a(3, kViewOrientations);
    for (int io = 0; io < kViewBins; ++io)
      for (int jo = 0; jo < kViewBins; ++jo) {
        const double th = theta_rad(io), ph = phi_rad(jo);
        a.col(orientation_index(io, jo)) =
            Eigen::Vector3d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      }
    return a;
  }();
  return axes;
}

Viewpoint ViewSpace::viewpoint(const ViewIndex& index, std::uint32_t votes) const {
  Viewpoint v;
  v.s = index.s;
  v.ip = index.ip;
  v.jp = index.jp;
  v.io = index.io;
  v.jo = index.jo;
  v.votes = votes;
  v.flat_index = ViewTensor::index(index);
  v.position_W = position_W(index.s, index.ip, index.jp);
  v.axis_W = axis_W(index.io, index.jo);
  return v;
}

}  // namespace insitu
