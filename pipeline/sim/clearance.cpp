#include "pipeline/sim/clearance.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <fcl/fcl.h>

#include "kernels/ur_kinematics.h"
#include "schemas/error.h"

namespace insitu {
namespace {

// GJK stops when the distance estimate improves by less than this (FCL's default is 1e-6).
constexpr double kGjkTolerance = 1e-9;
// Below this GJK distance (m) a pair is checked for contact before it is called separated.
constexpr double kContactCheckBelow_m = 1e-6;
// Segments shorter than this are spheres.
constexpr double kMinSegment_m = 1e-9;
constexpr int kMaxContacts = 16;

struct Body {
  std::shared_ptr<fcl::CollisionGeometryd> geometry;
  fcl::Transform3d X_WO = fcl::Transform3d::Identity();
  fcl::AABBd aabb_W;
  bool is_object = false;
  int index = -1;
};

// The shape's local bounding box, posed and re-boxed: |R| maps half extents to half extents.
fcl::AABBd world_aabb(fcl::CollisionGeometryd& geometry, const fcl::Transform3d& X_WO) {
  geometry.computeLocalAABB();
  const fcl::AABBd& local = geometry.aabb_local;
  const Eigen::Vector3d centre = X_WO * local.center();
  const Eigen::Vector3d half = X_WO.linear().cwiseAbs() * (0.5 * (local.max_ - local.min_));
  return fcl::AABBd(centre - half, centre + half);
}

std::shared_ptr<fcl::CollisionGeometryd> make_geometry(const Shape& shape,
                                                       const std::string& scene_file) {
  auto positive = [&](double value, const char* what) {
    if (!(value > 0.0) || !std::isfinite(value)) {
      throw InputError(scene_file, shape.json_path,
                       std::string(what) + " must be positive, got " + std::to_string(value));
    }
  };
  switch (shape.kind) {
    case Shape::Kind::kBox:
      for (int i = 0; i < 3; ++i) positive(shape.box_size_m[i], "box size");
      return std::make_shared<fcl::Boxd>(shape.box_size_m.x(), shape.box_size_m.y(),
                                         shape.box_size_m.z());
    case Shape::Kind::kCylinder:
      positive(shape.radius_m, "cylinder radius");
      positive(shape.height_m, "cylinder height");
      return std::make_shared<fcl::Cylinderd>(shape.radius_m, shape.height_m);
    case Shape::Kind::kSphere:
      positive(shape.radius_m, "sphere radius");
      return std::make_shared<fcl::Sphered>(shape.radius_m);
    case Shape::Kind::kMesh: {
      const TriangleMesh& mesh = shape.mesh_triangles();
      std::vector<fcl::Vector3d> vertices(mesh.num_vertices());
      for (int i = 0; i < mesh.num_vertices(); ++i) {
        vertices[i] = mesh.vertices.col(i).cast<double>();
      }
      std::vector<fcl::Triangle> triangles(mesh.num_triangles());
      for (int t = 0; t < mesh.num_triangles(); ++t) {
        triangles[t] = fcl::Triangle(mesh.triangles(0, t), mesh.triangles(1, t),
                                     mesh.triangles(2, t));
      }
      auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
      model->beginModel(mesh.num_triangles(), mesh.num_vertices());
      model->addSubModel(vertices, triangles);
      model->endModel();
      return model;
    }
  }
  throw std::logic_error("TrueClearance: unknown shape kind");
}

// The capsule's FCL frame: centred on the segment, local z along it.
fcl::Transform3d capsule_frame(const Capsule& c) {
  fcl::Transform3d X = fcl::Transform3d::Identity();
  X.translation() = 0.5 * (c.a_W + c.b_W);
  const Eigen::Vector3d axis = c.b_W - c.a_W;
  const double length = axis.norm();
  if (length >= kMinSegment_m) {
    X.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis / length)
                     .toRotationMatrix();
  }
  return X;
}

fcl::AABBd capsule_aabb(const Capsule& c) {
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(c.radius_m);
  return fcl::AABBd(c.a_W.cwiseMin(c.b_W) - r, c.a_W.cwiseMax(c.b_W) + r);
}

bool collide_pair(const fcl::CollisionGeometryd& a, const fcl::Transform3d& X_a, const Body& b,
                  bool want_contacts, double* depth_m) {
  // libccd (MPR) here: FCL 0.7's independent solver reports capsule-box penetration depths
  // with the wrong sign (-0.02 for 0.02 m), libccd's are right.
  fcl::CollisionRequestd request(want_contacts ? kMaxContacts : 1, want_contacts);
  request.gjk_solver_type = fcl::GST_LIBCCD;
  fcl::CollisionResultd result;
  fcl::collide(&a, X_a, b.geometry.get(), b.X_WO, request, result);
  if (!result.isCollision()) return false;
  if (depth_m != nullptr) {
    double depth = 0.0;
    for (std::size_t i = 0; i < result.numContacts(); ++i) {
      const double d = result.getContact(i).penetration_depth;
      if (std::isfinite(d)) depth = std::max(depth, d);
    }
    *depth_m = depth;
  }
  return true;
}

}  // namespace

struct TrueClearance::Impl {
  RobotConfig robot;
  Pose X_FS = Pose::Identity();
  std::vector<Body> bodies;
  // One FCL geometry per counted capsule slot (a capsule's length never changes with q).
  std::array<std::shared_ptr<fcl::CollisionGeometryd>, kNumArmCapsules> capsule_geometry;

  // Signed distance of one pair; see ClearanceQuery::distance_m.
  double pair_distance(const fcl::CollisionGeometryd& a, const fcl::Transform3d& X_a,
                       const Body& b) const {
    // The independent GJK for separated pairs: libccd's distance is wrong for some box pairs
    // in FCL 0.7 (flexible-collision-library/fcl issue 508), and the signed-distance request
    // with the independent solver trips an assertion; penetration comes from collide_pair().
    fcl::DistanceRequestd request;
    request.gjk_solver_type = fcl::GST_INDEP;
    request.distance_tolerance = kGjkTolerance;
    fcl::DistanceResultd result;
    const double d = fcl::distance(&a, X_a, b.geometry.get(), b.X_WO, request, result);
    if (d > kContactCheckBelow_m) return d;
    // Not colliding but within the contact check: a tiny positive gap, whatever GJK said.
    if (!collide_pair(a, X_a, b, false, nullptr)) {
      return std::max(d, std::numeric_limits<double>::min());
    }
    double depth = 0.0;
    try {
      collide_pair(a, X_a, b, true, &depth);
    } catch (const std::exception&) {
      depth = 0.0;  // libccd's penetration search failed (a known FCL 0.7 fault): depth unknown
    }
    return -depth;
  }
};

TrueClearance::TrueClearance(const Scene& scene) : impl_(std::make_unique<Impl>()) {
  impl_->robot = scene.robot;
  impl_->X_FS = scene.scanner.X_FS;
  const std::string scene_file = scene.file.string();
  auto add = [&](const std::vector<Shape>& shapes, bool is_object) {
    for (std::size_t i = 0; i < shapes.size(); ++i) {
      Body body;
      body.geometry = make_geometry(shapes[i], scene_file);
      body.X_WO = shapes[i].X_WO;
      body.aabb_W = world_aabb(*body.geometry, body.X_WO);
      body.is_object = is_object;
      body.index = static_cast<int>(i);
      impl_->bodies.push_back(std::move(body));
    }
  };
  add(scene.objects, true);
  add(scene.obstacles, false);

  std::array<Capsule, kNumArmCapsules> at_home;
  arm_capsules(impl_->robot, impl_->X_FS, impl_->robot.home_rad, at_home.data());
  for (int c = 0; c < kNumArmCapsules; ++c) {
    if (c == kCapsuleShoulderColumn) continue;
    const double length = (at_home[c].b_W - at_home[c].a_W).norm();
    if (length < kMinSegment_m) {
      impl_->capsule_geometry[c] = std::make_shared<fcl::Sphered>(at_home[c].radius_m);
    } else {
      impl_->capsule_geometry[c] = std::make_shared<fcl::Capsuled>(at_home[c].radius_m, length);
    }
  }
}

TrueClearance::~TrueClearance() = default;
TrueClearance::TrueClearance(TrueClearance&&) noexcept = default;
TrueClearance& TrueClearance::operator=(TrueClearance&&) noexcept = default;

std::array<Capsule, kNumArmCapsules> TrueClearance::capsules(const JointVector& q_rad) const {
  std::array<Capsule, kNumArmCapsules> out;
  arm_capsules(impl_->robot, impl_->X_FS, q_rad, out.data());
  return out;
}

int TrueClearance::num_shapes() const { return static_cast<int>(impl_->bodies.size()); }

ClearanceQuery TrueClearance::closest(const JointVector& q_rad) const {
  const auto body_W = capsules(q_rad);
  ClearanceQuery best;
  for (int c = 0; c < kNumArmCapsules; ++c) {
    const auto& geometry = impl_->capsule_geometry[c];
    if (!geometry) continue;
    const fcl::Transform3d X_c = capsule_frame(body_W[c]);
    const fcl::AABBd aabb_c = capsule_aabb(body_W[c]);
    for (const Body& body : impl_->bodies) {
      // The boxes' gap is a lower bound of the shapes' distance (0 when they overlap, and then
      // the pair may penetrate deeper than the best so far).
      const double lower_bound_m = aabb_c.distance(body.aabb_W);
      if (lower_bound_m > 0.0 && lower_bound_m >= best.distance_m) continue;
      const double d = impl_->pair_distance(*geometry, X_c, body);
      if (d < best.distance_m) {
        best = ClearanceQuery{d, c, body.is_object, body.index};
      }
    }
  }
  return best;
}

double TrueClearance::min_distance_m(const JointVector& q_rad) const {
  return closest(q_rad).distance_m;
}

bool TrueClearance::in_collision(const JointVector& q_rad) const {
  const auto body_W = capsules(q_rad);
  for (int c = 0; c < kNumArmCapsules; ++c) {
    const auto& geometry = impl_->capsule_geometry[c];
    if (!geometry) continue;
    const fcl::AABBd aabb_c = capsule_aabb(body_W[c]);
    const fcl::Transform3d X_c = capsule_frame(body_W[c]);
    for (const Body& body : impl_->bodies) {
      if (!aabb_c.overlap(body.aabb_W)) continue;
      if (collide_pair(*geometry, X_c, body, false, nullptr)) return true;
    }
  }
  return false;
}

}  // namespace insitu
