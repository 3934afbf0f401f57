#pragma once
/// @file
/// TrueClearance: the distance from the arm's body to the TRUE scene (objects and obstacles),
/// for the safety figures of the report and the simulator. Planners never see it.

#include <array>
#include <limits>
#include <memory>

#include "kernels/arm_geometry.h"
#include "schemas/robot_config.h"
#include "schemas/scene.h"

namespace insitu {

/// The nearest pair found by TrueClearance::closest().
struct ClearanceQuery {
  /// Metres. > 0: the gap between the body and the nearest shape; <= 0: in collision, minus the
  /// largest penetration depth FCL reports over the colliding pairs (0 where it reports none,
  /// e.g. touching). +inf when the scene has no shapes.
  double distance_m = std::numeric_limits<double>::infinity();
  int capsule = -1;              ///< ArmCapsule slot of the pair, -1 if none
  bool shape_is_object = false;  ///< which list of the scene the shape is from
  int shape_index = -1;          ///< index in Scene::objects or Scene::obstacles, -1 if none
};

/// The arm's capsules (kernels/arm_geometry.h, with the scene's robot and scanner mount) against
/// every shape of the scene, with FCL: boxes, cylinders and spheres as FCL primitives, meshes
/// (the scene's triangles, Shape::mesh, posed) as BVHs of OBBRSS.
///
/// Which capsules count: every one but kCapsuleShoulderColumn. That capsule lies on the joint-1
/// axis, so no joint moves it: it always rests on the mounting surface (in a scene, the floor or
/// table obstacle under the base), which is not a collision, and an obstacle overlapping it
/// would be a scene error no path could avoid. The other capsules start at the shoulder height
/// d1 (the lowest point of the shoulder housing is d1 - r_0 above the base plane), so a floor
/// under the base is at a real, positive distance from them and counts like any obstacle.
/// There is no self-collision test.
///
/// Accuracy: separated distances come from FCL's GJK (its independent solver, tolerance 1e-9;
/// tests/pipeline/clearance_test.cpp finds them within 1e-8 m of a brute force for capsules
/// against spheres, boxes and tilted boxes). Pairs closer than 1e-6 m are checked for contact
/// (FCL collide with libccd); a colliding pair's depth is libccd's MPR penetration depth, exact
/// for the axis-aligned cases tested, approximate in general. Meshes are surfaces: a capsule
/// wholly inside a closed mesh without touching its triangles is not seen as colliding, and a
/// mesh pair's depth is the deepest triangle contact.
///
/// Immutable after construction; the queries keep no state between calls.
class TrueClearance {
 public:
  /// @throws InputError naming the scene file and the shape's json_path for a non-positive
  ///         size or radius. @throws std::logic_error for a mesh shape whose triangles were
  ///         never read.
  explicit TrueClearance(const Scene& scene);
  ~TrueClearance();
  TrueClearance(TrueClearance&&) noexcept;
  TrueClearance& operator=(TrueClearance&&) noexcept;
  TrueClearance(const TrueClearance&) = delete;
  TrueClearance& operator=(const TrueClearance&) = delete;

  /// The smallest signed distance (m) from the arm at joint angles q_rad (radians) to the
  /// scene: see ClearanceQuery::distance_m. <= 0 when in_collision(q_rad), > 0 otherwise (both
  /// rest on the same FCL collide test for the pairs nearer than 1e-6 m).
  double min_distance_m(const JointVector& q_rad) const;

  /// Same, with the capsule and the shape of the nearest (or deepest) pair.
  ClearanceQuery closest(const JointVector& q_rad) const;

  /// True when any counted capsule touches or overlaps any shape (FCL collide; cheaper than a
  /// distance).
  bool in_collision(const JointVector& q_rad) const;

  /// The capsules the queries use at q_rad (world frame), kNumArmCapsules of them.
  std::array<Capsule, kNumArmCapsules> capsules(const JointVector& q_rad) const;

  int num_shapes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace insitu
