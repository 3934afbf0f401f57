#pragma once
/// @file
/// One simulated view of a scene's object, for the registration tests: the scanner placed on a
/// sphere around the object box (azimuth and elevation about its centre, at 1.6 times the box's
/// largest side, within [0.4, 1.2] m), looking at the centre, and the returns that fall inside
/// the box, in the world at the true pose.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "pipeline/sim/sim_scanner.h"
#include "schemas/scene.h"
#include "tests/support/analytic_scans.h"

namespace insitu::sim_views {

struct View {
  Pose X_WS;
  Eigen::Matrix3Xf p_W;  // object points (inside object_bbox) at the true pose
};

inline View take_view(const Scene& scene, const SimScanner& scanner, double azimuth_deg,
                      double elevation_deg, std::uint64_t seed) {
  const Eigen::Vector3d c = scene.object_bbox.center();
  const double distance_m = std::clamp(1.6 * scene.object_bbox.size().maxCoeff(), 0.4, 1.2);
  const double az = deg_to_rad(azimuth_deg), el = deg_to_rad(elevation_deg);
  View v;
  v.X_WS = analytic::look_at(
      c + distance_m * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                       std::sin(el)),
      c);
  RangeImage image;
  scanner.scan(v.X_WS, seed, &image);
  std::vector<Eigen::Vector3f> pts;
  for (int row = 0; row < image.height; ++row)
    for (int col = 0; col < image.width; ++col) {
      const float r = image.at(row, col);
      if (!RangeImage::is_hit(r)) continue;
      const Eigen::Vector3d p = v.X_WS * (r * pixel_ray_S(scene.scanner, row, col));
      if (scene.object_bbox.contains(p)) pts.push_back(p.cast<float>());
    }
  v.p_W.resize(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) v.p_W.col(static_cast<Eigen::Index>(i)) = pts[i];
  return v;
}

}  // namespace insitu::sim_views
