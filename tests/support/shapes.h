#pragma once
// Scene shapes built in code for tests (the scene file's SHAPE, without the loader).

#include <Eigen/Core>

#include "schemas/scene.h"

namespace insitu::testing {

inline Shape box(const Eigen::Vector3d& size, const Pose& X_WO = Pose::Identity()) {
  Shape s;
  s.kind = Shape::Kind::kBox;
  s.box_size_m = size;
  s.X_WO = X_WO;
  return s;
}
inline Shape box(const Eigen::Vector3d& size, const Eigen::Vector3d& centre) {
  Pose X_WO = Pose::Identity();
  X_WO.translation() = centre;
  return box(size, X_WO);
}
inline Shape sphere(double radius_m, const Eigen::Vector3d& centre) {
  Shape s;
  s.kind = Shape::Kind::kSphere;
  s.radius_m = radius_m;
  s.X_WO.translation() = centre;
  return s;
}
inline Shape cylinder(double radius_m, double height_m, const Pose& X_WO) {
  Shape s;
  s.kind = Shape::Kind::kCylinder;
  s.radius_m = radius_m;
  s.height_m = height_m;
  s.X_WO = X_WO;
  return s;
}
inline Shape cylinder(double radius_m, double height_m, const Eigen::Vector3d& centre) {
  Pose X_WO = Pose::Identity();
  X_WO.translation() = centre;
  return cylinder(radius_m, height_m, X_WO);
}

}  // namespace insitu::testing
