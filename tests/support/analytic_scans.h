#pragma once
/// @file
/// Analytic ground truth for registration tests and benchmarks: an object made of boxes,
/// spheres and capped cylinders, ray-cast exactly (closed-form intersections) by a scanner with
/// the contract §5 ray model and Gaussian range noise. Header-only; test/bench code only.

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "schemas/pose.h"
#include "schemas/range_image.h"

namespace insitu::analytic {

struct Box {
  Pose X_WB = Pose::Identity();                     ///< box frame B at the box centre
  Eigen::Vector3d half_m = Eigen::Vector3d::Ones();  ///< half extents along B's axes
};
struct Sphere {
  Eigen::Vector3d center_W = Eigen::Vector3d::Zero();
  double radius_m = 0.1;
};
/// Capped cylinder from base_W along axis_W (unit) for height_m.
struct Cylinder {
  Eigen::Vector3d base_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_W = Eigen::Vector3d::UnitZ();
  double radius_m = 0.05;
  double height_m = 0.2;
};

struct Object {
  std::vector<Box> boxes;
  std::vector<Sphere> spheres;
  std::vector<Cylinder> cylinders;
};

struct Hit {
  double t_m = std::numeric_limits<double>::infinity();
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();
};

inline void intersect(const Box& b, const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W, Hit* hit) {
  const Eigen::Vector3d o = b.X_WB.inverse() * o_W;
  const Eigen::Vector3d d = b.X_WB.linear().transpose() * d_W;
  double t_near = -std::numeric_limits<double>::infinity(), t_far = std::numeric_limits<double>::infinity();
  int axis = -1;
  double sign = 0;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (std::abs(o[a]) > b.half_m[a]) return;
      continue;
    }
    double t0 = (-b.half_m[a] - o[a]) / d[a];
    double t1 = (b.half_m[a] - o[a]) / d[a];
    double s = -1;  // entering through the -half face
    if (t0 > t1) { std::swap(t0, t1); s = 1; }
    if (t0 > t_near) { t_near = t0; axis = a; sign = s; }
    t_far = std::min(t_far, t1);
  }
  if (axis < 0 || t_near > t_far || t_near <= 0 || t_near >= hit->t_m) return;
  hit->t_m = t_near;
  Eigen::Vector3d n_B = Eigen::Vector3d::Zero();
  n_B[axis] = sign;
  hit->normal_W = b.X_WB.linear() * n_B;
}

inline void intersect(const Sphere& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  const Eigen::Vector3d oc = o - s.center_W;
  const double bq = oc.dot(d);
  const double c = oc.squaredNorm() - s.radius_m * s.radius_m;
  const double disc = bq * bq - c;
  if (disc < 0) return;
  const double t = -bq - std::sqrt(disc);
  if (t <= 0 || t >= hit->t_m) return;
  hit->t_m = t;
  hit->normal_W = (o + t * d - s.center_W).normalized();
}

inline void intersect(const Cylinder& cyl, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  const Eigen::Vector3d& a = cyl.axis_W;
  const Eigen::Vector3d oc = o - cyl.base_W;
  // Side: |(oc + t d) - ((oc + t d)·a) a|^2 = r^2.
  const Eigen::Vector3d dp = d - d.dot(a) * a;
  const Eigen::Vector3d op = oc - oc.dot(a) * a;
  const double A = dp.squaredNorm();
  const double B = op.dot(dp);
  const double C = op.squaredNorm() - cyl.radius_m * cyl.radius_m;
  if (A > 1e-15) {
    const double disc = B * B - A * C;
    if (disc >= 0) {
      const double t = (-B - std::sqrt(disc)) / A;
      const double h = (oc + t * d).dot(a);
      if (t > 0 && t < hit->t_m && h >= 0 && h <= cyl.height_m) {
        hit->t_m = t;
        const Eigen::Vector3d rel = oc + t * d;
        hit->normal_W = (rel - rel.dot(a) * a).normalized();
      }
    }
  }
  // Caps.
  const double da = d.dot(a);
  if (std::abs(da) > 1e-15) {
    for (double h : {0.0, cyl.height_m}) {
      const double t = (h - oc.dot(a)) / da;
      if (t <= 0 || t >= hit->t_m) continue;
      const Eigen::Vector3d rel = oc + t * d;
      if ((rel - rel.dot(a) * a).squaredNorm() > cyl.radius_m * cyl.radius_m) continue;
      hit->t_m = t;
      hit->normal_W = h == 0.0 ? Eigen::Vector3d(-a) : a;
    }
  }
}

inline Hit cast(const Object& obj, const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W) {
  Hit hit;
  for (const Box& b : obj.boxes) intersect(b, o_W, d_W, &hit);
  for (const Sphere& s : obj.spheres) intersect(s, o_W, d_W, &hit);
  for (const Cylinder& c : obj.cylinders) intersect(c, o_W, d_W, &hit);
  return hit;
}

/// One simulated scan: the hit points in W (at the TRUE scanner pose) and their true normals.
struct Scan {
  Eigen::Matrix3Xf p_W;
  Eigen::Matrix3Xf n_W;  ///< true surface normals, outward
};

/// Casts a width x height grid (contract §5 rays) from X_WS. Range noise N(0, noise_sigma_m)
/// along each ray; hits beyond max_range_m or steeper than breakdown_angle_rad are dropped.
inline Scan scan(const Object& obj, const Pose& X_WS, int width, int height, double fov_rad,
                 double noise_sigma_m, std::mt19937_64& rng, double max_range_m = 3.0,
                 double breakdown_angle_rad = deg_to_rad(70.0)) {
  std::normal_distribution<double> noise(0.0, noise_sigma_m);
  std::vector<Eigen::Vector3f> pts, nrm;
  const Eigen::Vector3d o = X_WS.translation();
  const double cos_breakdown = std::cos(breakdown_angle_rad);
  for (int row = 0; row < height; ++row)
    for (int col = 0; col < width; ++col) {
      const Eigen::Vector3d d = X_WS.linear() * pixel_ray_S(width, height, fov_rad, row, col);
      const Hit hit = cast(obj, o, d);
      if (!(hit.t_m < max_range_m)) continue;
      if (-hit.normal_W.dot(d) < cos_breakdown) continue;
      const double range = hit.t_m + (noise_sigma_m > 0 ? noise(rng) : 0.0);
      pts.push_back((o + range * d).cast<float>());
      nrm.push_back(hit.normal_W.cast<float>());
    }
  Scan s;
  s.p_W.resize(3, static_cast<Eigen::Index>(pts.size()));
  s.n_W.resize(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) {
    s.p_W.col(static_cast<Eigen::Index>(i)) = pts[i];
    s.n_W.col(static_cast<Eigen::Index>(i)) = nrm[i];
  }
  return s;
}

/// Scanner pose at `eye_W` looking at `target_W` (+z toward it), +y as close to `down_W` as
/// possible (the image's rows run down).
inline Pose look_at(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W,
                    const Eigen::Vector3d& down_W = -Eigen::Vector3d::UnitZ()) {
  const Eigen::Vector3d z = (target_W - eye_W).normalized();
  const Eigen::Vector3d x = down_W.cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Pose X = Pose::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = y;
  X.linear().col(2) = z;
  X.translation() = eye_W;
  return X;
}

/// A chair-like object with enough geometric constraint in any view: a seat and a tilted back
/// (boxes), four legs and a post (cylinders), a ball on the seat, on a floor slab. Centred near
/// (0, 0, 0.4) m.
inline Object chair_object(bool with_floor = true) {
  Object obj;
  Box seat;
  seat.X_WB.translation() = Eigen::Vector3d(0, 0, 0.45);
  seat.half_m = Eigen::Vector3d(0.22, 0.2, 0.02);
  obj.boxes.push_back(seat);
  Box back;
  back.X_WB = pose_from_xyz_rpy_deg(Eigen::Vector3d(-0.2, 0, 0.72), Eigen::Vector3d(0, -12, 0));
  back.half_m = Eigen::Vector3d(0.02, 0.2, 0.25);
  obj.boxes.push_back(back);
  Box block;  // a rotated block on the seat: breaks the symmetry of the rest
  block.X_WB = pose_from_xyz_rpy_deg(Eigen::Vector3d(0.08, -0.1, 0.52), Eigen::Vector3d(0, 0, 30));
  block.half_m = Eigen::Vector3d(0.06, 0.04, 0.05);
  obj.boxes.push_back(block);
  if (with_floor) {
    Box floor;
    floor.X_WB.translation() = Eigen::Vector3d(0, 0, -0.01);
    floor.half_m = Eigen::Vector3d(1.5, 1.5, 0.01);
    obj.boxes.push_back(floor);
  }
  for (double x : {-0.19, 0.19})
    for (double y : {-0.17, 0.17}) {
      Cylinder leg;
      leg.base_W = Eigen::Vector3d(x, y, 0.0);
      leg.radius_m = 0.02;
      leg.height_m = 0.43;
      obj.cylinders.push_back(leg);
    }
  Cylinder post;
  post.base_W = Eigen::Vector3d(0.12, 0.11, 0.47);
  post.radius_m = 0.035;
  post.height_m = 0.15;
  obj.cylinders.push_back(post);
  Sphere ball;
  ball.center_W = Eigen::Vector3d(-0.05, 0.08, 0.55);
  ball.radius_m = 0.08;
  obj.spheres.push_back(ball);
  return obj;
}

/// A scanner pose error: the robot reports X_WS_true * delta, where delta (in the scanner
/// frame) is a rotation of angle_rad about a random axis and a translation of length
/// translation_m in a random direction. Returns the reported pose.
inline Pose perturbed_pose(const Pose& X_WS_true, double translation_m, double angle_rad,
                           std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
  const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
  Pose delta = Pose::Identity();
  delta.linear() = Eigen::AngleAxisd(angle_rad, axis).toRotationMatrix();
  delta.translation() = translation_m * dir;
  return X_WS_true * delta;
}

/// Registration error of an estimated world correction X_est against the true one X_true
/// (both map reported-world points to true-world points): the rotation angle of
/// X_est⁻¹ X_true, and the displacement X_est c - X_true c at the source centroid c.
struct PoseError {
  double translation_m = 0;
  double rotation_rad = 0;
};
inline PoseError pose_error(const Pose& X_est, const Pose& X_true, const Eigen::Vector3d& c_W) {
  PoseError e;
  e.translation_m = (X_est * c_W - X_true * c_W).norm();
  e.rotation_rad = Eigen::AngleAxisd((X_est.linear().transpose() * X_true.linear())).angle();
  return e;
}

}  // namespace insitu::analytic
