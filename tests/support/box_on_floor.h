#pragma once
/// @file
/// An analytic box on a floor for the integration and target tests: the scene (the box is the
/// object, the floor an obstacle), scanner poses around it, and the box's exact geometry -- its
/// faces, and the silhouette edges and occlusion planes seen from a given eye. Header-only; test
/// code only.

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "schemas/pose.h"
#include "schemas/scene.h"

namespace insitu::box_on_floor {

/// An axis-aligned box of half extents half_m centred at center_W, standing on the floor z = 0.
struct Box {
  Eigen::Vector3d center_W{0.8, 0.0, 0.06};
  Eigen::Vector3d half_m{0.10, 0.075, 0.06};
};

/// The box as the scene's only object, a 3 m x 3 m x 2 cm floor slab (top at z = 0) as an
/// obstacle, object_bbox the box grown by 1 cm sideways and on top, starting 5 mm above the
/// floor (so that no floor return, 1 mm noise included, lies inside it).
inline Scene make_scene(const Box& box = {}) {
  Scene scene;
  scene.name = "box_on_floor";
  Shape object;
  object.kind = Shape::Kind::kBox;
  object.X_WO.translation() = box.center_W;
  object.box_size_m = 2.0 * box.half_m;
  object.json_path = "/objects/0";
  scene.objects.push_back(object);
  Shape floor;
  floor.kind = Shape::Kind::kBox;
  floor.X_WO.translation() = Eigen::Vector3d(0.0, 0.0, -0.01);
  floor.box_size_m = Eigen::Vector3d(3.0, 3.0, 0.02);
  floor.json_path = "/obstacles/0";
  scene.obstacles.push_back(floor);
  const Eigen::Vector3d margin(0.01, 0.01, 0.01);
  scene.object_bbox.min = box.center_W - box.half_m - margin;
  scene.object_bbox.min.z() = 0.005;
  scene.object_bbox.max = box.center_W + box.half_m + margin;
  scene.workspace.box = {Eigen::Vector3d(-0.5, -1.5, -0.1), Eigen::Vector3d(2.0, 1.5, 1.5)};
  scene.workspace.resolution_m = 0.02;
  return scene;
}

/// The scanner frame at eye_W looking at target_W (+z towards it), +y (down the image) as close
/// to world -z as possible.
inline Pose look_at(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W) {
  const Eigen::Vector3d z = (target_W - eye_W).normalized();
  const Eigen::Vector3d x = (-Eigen::Vector3d::UnitZ()).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Pose X = Pose::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = y;
  X.linear().col(2) = z;
  X.translation() = eye_W;
  return X;
}

/// A scanner at distance_m from `center_W`, at azimuth and elevation (degrees, about world z and
/// above the xy plane), looking at it.
inline Pose view(const Eigen::Vector3d& center_W, double distance_m, double azimuth_deg,
                 double elevation_deg) {
  const double az = deg_to_rad(azimuth_deg), el = deg_to_rad(elevation_deg);
  const Eigen::Vector3d eye =
      center_W + distance_m * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                              std::sin(el));
  return look_at(eye, center_W);
}

/// An edge of the box and the outward normals of its two faces.
struct Edge {
  Eigen::Vector3d a_W, b_W;
  Eigen::Vector3d n0_W, n1_W;
  bool on_floor = false;  ///< a bottom edge (the floor hides it: never a silhouette)
};

/// The box's 12 edges.
inline std::vector<Edge> edges(const Box& box) {
  std::vector<Edge> out;
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int su : {-1, 1})
      for (int sv : {-1, 1}) {
        Edge e;
        Eigen::Vector3d offset = Eigen::Vector3d::Zero();
        offset[u] = su * box.half_m[u];
        offset[v] = sv * box.half_m[v];
        Eigen::Vector3d along = Eigen::Vector3d::Zero();
        along[axis] = box.half_m[axis];
        e.a_W = box.center_W + offset - along;
        e.b_W = box.center_W + offset + along;
        e.n0_W = Eigen::Vector3d::Unit(u) * su;
        e.n1_W = Eigen::Vector3d::Unit(v) * sv;
        e.on_floor = (u == 2 && su < 0) || (v == 2 && sv < 0);
        out.push_back(e);
      }
  }
  return out;
}

/// Whether the face with outward normal n through point p faces the eye.
inline bool faces(const Eigen::Vector3d& n_W, const Eigen::Vector3d& p_W, const Eigen::Vector3d& eye_W) {
  return n_W.dot(eye_W - p_W) > 0.0;
}

/// A silhouette edge seen from eye_W: one face towards the eye, the other away; with the plane
/// through the eye and the edge (the occlusion surface behind the edge is the part of that plane
/// beyond the edge) and its unit normal oriented away from the box (towards the side the rays
/// grazing the edge pass on), and the outward normal of the hidden face.
struct Silhouette {
  Edge edge;
  Eigen::Vector3d occlusion_normal_W;
  Eigen::Vector3d hidden_normal_W;
  Eigen::Vector3d seen_normal_W;
};

inline std::vector<Silhouette> silhouettes(const Box& box, const Eigen::Vector3d& eye_W) {
  std::vector<Silhouette> out;
  for (const Edge& e : edges(box)) {
    if (e.on_floor) continue;
    const bool f0 = faces(e.n0_W, e.a_W, eye_W), f1 = faces(e.n1_W, e.a_W, eye_W);
    if (f0 == f1) continue;
    Silhouette s;
    s.edge = e;
    s.seen_normal_W = f0 ? e.n0_W : e.n1_W;
    s.hidden_normal_W = f0 ? e.n1_W : e.n0_W;
    Eigen::Vector3d n = (e.b_W - e.a_W).cross(e.a_W - eye_W).normalized();
    if (n.dot(box.center_W - e.a_W) > 0.0) n = -n;
    s.occlusion_normal_W = n;
    out.push_back(s);
  }
  return out;
}

/// Distance from p to the segment ab.
inline double distance_to_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

/// Distance from p to the box's surface (exact, for an axis-aligned box).
inline double distance_to_box(const Box& box, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d d = (p_W - box.center_W).cwiseAbs() - box.half_m;
  const double outside = d.cwiseMax(0.0).norm();
  const double inside = std::min(d.maxCoeff(), 0.0);
  return outside > 0.0 ? outside : -inside;
}

}  // namespace insitu::box_on_floor
